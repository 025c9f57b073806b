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
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    method: str | None = None,
    command: str = "estimate",
) -> Recording:
    """Read ``path`` with every stream :func:`required_roles` names for estimation.

    method : the estimation method, named in the error (every method needs the
    same roles; None is the config's ``[estimation] method`` or wls, ``""``
    names none); command : what is run (``estimate``, ``excitation``, ...).
    Raises MissingStreamError naming the missing role and its topic, the
    command, the setup (``one-sensor setup (ft_wrist)``, ...) and the method,
    and the closest topics present with their types.
    """
    from phri_analysis.io import read_recording

    roles = required_roles(config)
    meth = str(config.section("estimation").get("method", "wls")) if method is None else method
    how = f" (method {meth})" if meth else ""
    needed_by = f"needed by {command}{how} on the {config.setup_name()}"
    return read_recording(path, config, require=roles, needed_by=needed_by)
