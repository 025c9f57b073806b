"""Importers and writers of recordings: ROS 1/2 bags, MCAP, CSV + Qualisys, Parquet.

* :func:`read_recording` — any supported recording -> :class:`~phri_analysis.recording.Recording`
* :func:`write_recording` — a Recording -> ``mcap``, ``rosbag2``, ``db3``, ``bag`` or ``csv``
* :func:`inspect_recording` — what a recording holds, without decoding everything
"""

from phri_analysis.io.writers import FORMATS, write_recording

__all__ = ["FORMATS", "write_recording"]
