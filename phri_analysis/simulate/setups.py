"""The simulator's sensor setups and pose sources, each written with its truth.

:data:`SETUPS` names what :func:`simulate_setup` writes, in one folder:
``trial.<ext>`` (the recording), ``setup.toml`` (the trial config that reads
it), ``truth.json`` and whatever else the setup needs (a URDF):

* ``paper`` — the paper's two sensors, PoseStamped, mocap (the baseline);
* ``wrist`` — one F/T sensor between flange and object, no human, no mocap
  (:func:`wrist_config`, equal to ``data/configs/wrist_setup.toml``).

Every setup runs the identification motion of :func:`simulate_identification`
(the paper's excitation), so their estimates compare one to one.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.dynamics import InertialParameters
from phri_analysis.errors import ConfigError
from phri_analysis.fsutil import atomic_dir
from phri_analysis.simulate.trial import simulate_identification
from phri_analysis.simulate.truth import SensorNoise, Truth, write_truth

__all__ = ["SETUPS", "WrittenSetup", "simulate_setup", "wrist_config"]

SETUPS: tuple[str, ...] = ("paper", "wrist")

_SUFFIX = {"mcap": ".mcap", "bag": ".bag", "rosbag2": "", "db3": ""}

#: The wrist sensor: 4 cm along z of the flange r, turned 45° about z.
WRIST_MAPPING: Mapping[str, Any] = {
    "streams": {"robot_pose": "/robot/ee_pose"},
    "ft_sensors": {
        "ft_wrist": {
            "topic": "/wrist/ft",
            "sign": 1,
            "p_r_s_m": [0.0, 0.0, 0.04],
            "q_r_s_xyzw": [0.0, 0.0, 0.3826834323650898, 0.9238795325112867],
        }
    },
}


def wrist_config() -> TrialConfig:
    """One F/T sensor on the wrist (data/configs/wrist_setup.toml)."""
    return TrialConfig.from_mapping(WRIST_MAPPING, source="wrist setup")


@dataclass(frozen=True, eq=False)
class WrittenSetup:
    """What :func:`simulate_setup` wrote: the recording, its config and truth."""

    folder: Path
    path: Path
    config: TrialConfig
    truth: Truth


def simulate_setup(
    name: str,
    folder: str | os.PathLike[str],
    *,
    rng: np.random.Generator,
    body: InertialParameters | None = None,
    fmt: str = "mcap",
    duration_s: float = 30.0,
    noise: SensorNoise | None = None,
    seed: int | None = None,
    force: bool = False,
) -> WrittenSetup:
    """Simulate the identification run on setup ``name`` and write it into ``folder``.

    fmt : ``mcap``, ``bag``, ``rosbag2`` or ``db3``.  The folder is written
    atomically (nothing is left on failure) and replaced only with ``force``.
    """
    from phri_analysis.io import write_recording

    if name not in SETUPS:
        msg = f"unknown setup {name!r}; expected one of {', '.join(SETUPS)}"
        raise ConfigError(msg)
    if fmt not in _SUFFIX:
        msg = f"setup {name}: format {fmt!r} not written; expected one of {', '.join(_SUFFIX)}"
        raise ConfigError(msg)
    cfg = wrist_config() if name == "wrist" else paper_setup()
    sim = simulate_identification(
        rng=rng, duration_s=duration_s, body=body, config=cfg, noise=noise, seed=seed
    )
    out = Path(folder)
    trial = f"trial{_SUFFIX[fmt]}"
    with atomic_dir(out, force=force) as tmp:
        write_recording(sim.recording, tmp / trial, fmt=fmt, config=cfg)
        write_truth(tmp / "truth.json", sim.truth)
        (tmp / "setup.toml").write_text(
            f"# phri simulate setup {name}: the config that reads {trial}\n" + cfg.to_toml(),
            encoding="utf-8",
        )
    return WrittenSetup(out, out / trial, cfg, sim.truth)
