"""Setups and pose sources: a recording's raw streams -> the streams preprocessing needs.

Between :mod:`phri_analysis.io` (which decodes what a file holds) and
:mod:`phri_analysis.preprocess` (which wants every F/T sensor of the setup and
one ``robot_pose`` stream):

* :func:`required_roles` — the streams a setup needs for estimation, each with its role
* :func:`read_trial` — read a recording for estimation: every role present, the
  pose built from its source (``[pose] source``: a topic, a TF chain, joints + URDF),
  else one MissingStreamError naming the missing role, the setup and the method
"""

from __future__ import annotations

import os

from phri_analysis.config import TrialConfig
from phri_analysis.errors import MissingStreamError
from phri_analysis.recording import Recording

__all__ = ["read_trial", "required_roles"]


def required_roles(config: TrialConfig) -> dict[str, str]:
    """Stream name -> its role in the setup, for the streams estimation needs."""
    roles = {
        s.name: f"F/T sensor {s.name} (topic {s.topic}, sign {s.sign:+d})"
        for s in config.wrench_sensors()
    }
    roles["robot_pose"] = f"robot pose (topic {config.streams.robot_pose})"
    return roles


def read_trial(
    path: str | os.PathLike[str], config: TrialConfig, *, method: str | None = None
) -> Recording:
    """Read ``path`` with every stream :func:`required_roles` names for estimation.

    method : the estimation method, named in the error (every method needs the
    same roles).  Raises MissingStreamError naming the missing role, the setup
    (``one-sensor setup (ft_wrist)``, ...) and the method, with what is present.
    """
    from phri_analysis.io import read_recording

    roles = required_roles(config)
    try:
        return read_recording(path, config, require=tuple(roles))
    except MissingStreamError as err:
        rec = read_recording(path, config, require=())
        missing = [n for n in roles if n not in rec.streams or not len(rec[n])]
        if not missing:  # pragma: no cover - the reader and this check agree
            raise
        what = "; ".join(roles[n] for n in missing)
        msg = (
            f"estimate (method {method or 'wls'}) on the {config.setup_name()} needs {what}, "
            f"missing from the recording: {err}"
        )
        raise MissingStreamError(msg) from err
