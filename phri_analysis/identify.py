"""One call from a file to a diagnosed fit: ``phri estimate`` and ``phri calibrate``.

* :func:`identify` — a recording (time series or static holds, chosen by the data
  or by ``static``) or a table of holds -> :class:`Identification`: the fit and its
  :class:`~phri_analysis.estimation.diagnosis.Diagnosis`;
* :func:`calibrate` — a static set -> :class:`Calibration`: the fit and the
  ``[calibration]`` snippet (biases, payload) that later recordings get applied.

Above io, sources, preprocess and estimation; the CLI prints what these return.
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.config import TrialConfig
from phri_analysis.errors import ConfigError, ExcitationError
from phri_analysis.estimation.diagnosis import Diagnosis, diagnose_static, diagnose_trial
from phri_analysis.estimation.estimate import Estimate, estimate, resolve_require
from phri_analysis.estimation.static import (
    HoldSet,
    StaticFit,
    fit_static,
    holds_from_recording,
    holds_from_table,
    is_static_recording,
    sensor_mounts,
    static_settings,
)
from phri_analysis.io.holds import HoldTable, is_hold_table, read_hold_table
from phri_analysis.preprocess.calibration import apply_calibration
from phri_analysis.recording import Recording

__all__ = ["Calibration", "Identification", "calibrate", "identify"]

Array = NDArray[np.float64]

_NOT_ASSESSED = "not assessed: the model does not fit the data (see diagnosis)"


@dataclass(frozen=True, eq=False)
class Identification:
    """A diagnosed fit of one recording or table.

    mode : ``time series`` or ``static``; mode_reason : why (said to the user);
    estimate : the time-series :class:`Estimate` or None; static : the
    :class:`StaticFit` or None; holds : the holds fitted (static); diagnosis.
    """

    source: str
    mode: str
    mode_reason: str
    estimate: Estimate | None
    static: StaticFit | None
    holds: HoldSet | None
    diagnosis: Diagnosis
    preprocess_mode: str | None = None
    signals: Any = None

    @property
    def trusted(self) -> bool:
        return self.diagnosis.trusted

    def excitation_verdict(self) -> str:
        """The excitation verdict, never "all identifiable" for data the model does not fit."""
        if self.diagnosis.problems:
            return _NOT_ASSESSED
        if self.static is not None:
            u = self.static.unidentifiable
            return "all parameters identifiable" if not u else "not identifiable: " + ", ".join(u)
        assert self.estimate is not None
        return self.estimate.excitation.verdict

    def to_dict(self) -> dict[str, Any]:
        body: dict[str, Any]
        if self.static is not None:
            body = self.static.to_dict()
            body["excitation"] = {"verdict": self.excitation_verdict()}
        else:
            assert self.estimate is not None
            body = self.estimate.to_dict()
            body["excitation"] = {**body["excitation"], "verdict": self.excitation_verdict()}
        return {
            "recording": self.source,
            **body,
            # "mode" stays the preprocessing's (smoothed, causal) for time series
            "mode": self.preprocess_mode or "static",
            "fit_mode": self.mode,
            "mode_reason": self.mode_reason,
            "trusted": self.trusted,
            "diagnosis_summary": self.diagnosis.to_dict(),
            "diagnosis": self.diagnosis.to_list(),
        }


def _static_fit(
    holds: HoldSet,
    config: TrialConfig,
    recording: Recording | None,
    rotation: bool | None,
    gravity: bool | None,
) -> tuple[StaticFit, Diagnosis]:
    mounts = sensor_mounts(config, holds.sensors)

    def refit(h: HoldSet, m: Any) -> StaticFit:
        return fit_static(
            h, m, config=config, estimate_rotation=rotation, estimate_gravity=gravity
        )

    fit = refit(holds, mounts)
    diag = diagnose_static(holds, fit, mounts, config, recording=recording, refit=refit)
    return fit, diag


def _joint_orientations(table: HoldTable, config: TrialConfig) -> Array:
    """R_w_r (K, 3, 3) of a joint-angle table by the URDF of ``[pose]`` (source = "joints")."""
    from phri_analysis.sources import pose_source_path
    from phri_analysis.sources.joints import load_chain

    pose = config.pose
    if pose.source != "joints":
        msg = (
            f"{table.source}: the table gives joint angles; the config needs [pose] "
            'source = "joints" with urdf, parent_frame (w) and child_frame (r) to turn them '
            "into orientations (docs/YOUR_LAB.md)"
        )
        raise ConfigError(msg)
    chain = load_chain(pose_source_path(config), pose.parent_frame, pose.child_frame)
    assert table.joints is not None
    if table.joints.shape[1] != len(chain.moving):
        msg = (
            f"{table.source}: {table.joints.shape[1]} joint columns (q1..q"
            f"{table.joints.shape[1]}) but the URDF chain {chain.base} -> {chain.tip} moves "
            f"{len(chain.moving)} joints ({', '.join(chain.moving)}, base to tip)"
        )
        raise ConfigError(msg)
    return np.asarray(chain.transforms(table.joints)[:, :3, :3], dtype=np.float64)


def _table_holds(path: Path, config: TrialConfig) -> HoldSet:
    sensors = config.wrench_sensors()
    if len(sensors) != 1:
        msg = (
            f"{path}: a table of holds holds one sensor's readings; the {config.setup_name()} "
            "has several (declare the one sensor in [ft_sensors])"
        )
        raise ConfigError(msg)
    table = read_hold_table(path)
    if table.orientation == "joints":
        table = replace(table, R_w_r=_joint_orientations(table, config))
    return holds_from_table(table, sensor=sensors[0].name)


def _check_static_require(fit: StaticFit, require: Collection[str] | str | None) -> None:
    wanted = resolve_require(require)
    if any(w.startswith("J_") for w in wanted):
        msg = "a static set cannot identify the inertia (nothing accelerates); drop --require"
        raise ExcitationError(msg)
    names = {"m": "m", "c_x": "h_x", "c_y": "h_y", "c_z": "h_z"}
    missing = [w for w in wanted if names.get(w, w) in fit.unidentifiable]
    if missing:
        msg = (
            f"the static set cannot identify {', '.join(missing)}, which "
            f"{'was' if len(missing) == 1 else 'were'} required; add holds with gravity along "
            "other axes of the sensor"
        )
        raise ExcitationError(msg)


def identify(
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    method: str | None = None,
    offsets: bool = False,
    causal: bool = False,
    require: Collection[str] | str | None = None,
    static: bool | None = None,
    estimate_rotation: bool | None = None,
    estimate_gravity: bool | None = None,
) -> Identification:
    """Fit and diagnose ``path``: a table of holds, or a recording — static holds when
    ``static`` is True or (None) when the pose is still in enough holds, else a time series.
    """
    from phri_analysis._blas import single_threaded_blas

    # one BLAS thread: the products are small (chunks of 2^15 rows, 10-19 columns) and
    # a second thread waits more than it works (60 s trial, load 2.5: 5.1-6.1 s -> 3.5-3.9 s)
    with single_threaded_blas():
        return _identify(
            path,
            config,
            method=method,
            offsets=offsets,
            causal=causal,
            require=require,
            static=static,
            estimate_rotation=estimate_rotation,
            estimate_gravity=estimate_gravity,
        )


def _identify(
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    method: str | None,
    offsets: bool,
    causal: bool,
    require: Collection[str] | str | None,
    static: bool | None,
    estimate_rotation: bool | None,
    estimate_gravity: bool | None,
) -> Identification:
    from phri_analysis.preprocess import preprocess

    p = Path(path)
    if is_hold_table(p):
        holds = _table_holds(p, config)
        fit, diag = _static_fit(holds, config, None, estimate_rotation, estimate_gravity)
        _check_static_require(fit, require)
        return Identification(str(p), "static", "a table of holds", None, fit, holds, diag)
    from phri_analysis.streamed import trial_spill

    # a long recording runs in blocks: an MCAP file decoded in pieces, anything else
    # read whole and moved to disk before preprocessing
    rec, sp = trial_spill(p, config, method=method, static=static)
    if sp is not None:
        done = _identify_spill(sp, p, config, method, offsets, causal, require, static)
        if isinstance(done, Identification):
            return done
        rec = done
    assert rec is not None
    st = static_settings(config)
    if static is None:
        chosen = is_static_recording(rec, config, st)
        reason = (
            "static holds: the pose is still in holds covering most of the recording "
            "(chosen from the data; --no-static for a time-series fit)"
            if chosen
            else "time series: the pose moves (not a set of static holds)"
        )
    else:
        chosen = static
        reason = "static holds (--static)" if static else "time series (--no-static)"
    if chosen:
        calibrated = apply_calibration(rec, config)
        holds = holds_from_recording(calibrated, config, st)
        fit, diag = _static_fit(holds, config, calibrated, estimate_rotation, estimate_gravity)
        _check_static_require(fit, require)
        return Identification(str(p), "static", reason, None, fit, holds, diag)
    signals = preprocess(rec, config, mode="causal" if causal else "smoothed")
    est = estimate(signals, method=method, offsets=offsets, config=config, require=require)
    diag = diagnose_trial(rec, signals, est, config)
    return Identification(
        str(p),
        "time series",
        reason,
        est,
        None,
        None,
        diag,
        preprocess_mode=signals.log.mode,
        signals=signals,
    )


def _identify_spill(
    sp: Any,
    path: Path,
    config: TrialConfig,
    method: str | None,
    offsets: bool,
    causal: bool,
    require: Collection[str] | str | None,
    static: bool | None,
) -> Identification | Recording:
    """A long recording estimated in blocks (:mod:`phri_analysis.streamed`), or read back
    whole from its spill when blocks do not apply (short, static holds, unsorted stamps).
    Closes the spill."""
    from phri_analysis.preprocess.blocked import NotStreamableError
    from phri_analysis.streamed import STREAM_MIN_SAMPLES, fit_spill, is_static_spill

    with sp:
        ref = config.reference_sensor()
        short = ref not in sp or sp[ref].n < STREAM_MIN_SAMPLES
        if short or (static is None and is_static_spill(sp, config)):
            return sp.whole()  # type: ignore[no-any-return]
        try:
            fit = fit_spill(
                sp, path, config, method=method, offsets=offsets, causal=causal, require=require
            )
        except NotStreamableError:
            return sp.whole()  # type: ignore[no-any-return]
    return Identification(
        str(path),
        "time series",
        fit.reason,
        fit.estimate,
        None,
        None,
        fit.diagnosis,
        preprocess_mode=fit.mode,
        signals=fit.signals,
    )


@dataclass(frozen=True, eq=False)
class Calibration:
    """A static calibration: the fit, its diagnosis and the ``[calibration]`` snippet."""

    source: str
    sensor: str
    fit: StaticFit
    holds: HoldSet
    diagnosis: Diagnosis
    snippet: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "recording": self.source,
            "sensor": self.sensor,
            **self.fit.to_dict(),
            "trusted": self.diagnosis.trusted,
            "diagnosis_summary": self.diagnosis.to_dict(),
            "diagnosis": self.diagnosis.to_list(),
            "snippet": self.snippet,
        }


def _toml_list(v: Any) -> str:
    return "[" + ", ".join(repr(float(x)) for x in np.asarray(v).ravel()) + "]"


def calibration_snippet(fit: StaticFit, config: TrialConfig, source: str) -> str:
    """The ``[calibration]`` lines (and a new mounting when it was estimated)."""
    (name,) = fit.sensors
    lines = [
        f"# phri calibrate {source}: {fit.n_holds} holds, residual {fit.residual_ratio:.3g}× the "
        "sensor noise",
        "[calibration]",
        f"bias_{name} = {_toml_list(fit.bias)}",
        f"payload_mass_kg_{name} = {fit.mass_kg!r}",
        f"payload_com_m_{name} = {_toml_list(fit.com_s_m)}",
    ]
    if fit.rotation_deg is not None:
        from phri_analysis.estimation.diagnosis import sensor_snippet

        mount = sensor_mounts(config, (name,))[0]
        Q = mount.R_r_s.T @ fit.R_r_s
        lines += ["", f"# the sensor's mounting, {fit.rotation_deg:.3f}° from the configured one"]
        lines += sensor_snippet(config, mount, Q=Q).splitlines()
    return "\n".join(lines) + "\n"


def calibrate(
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    estimate_rotation: bool | None = None,
    estimate_gravity: bool | None = None,
) -> Calibration:
    """Fit a static set (recording or table of holds) of a one-sensor setup and write
    the ``[calibration]`` snippet.  Biases and payload already in the config are not
    applied (they are what is measured); ``invert_pose`` is."""
    p = Path(path)
    sensors = config.wrench_sensors()
    if len(sensors) != 1:
        msg = (
            f"calibrate: the {config.setup_name()} has {len(sensors)} sensors on one object, "
            "whose biases are not separable; calibrate each sensor in a one-sensor setup "
            "([ft_sensors] with that sensor only)"
        )
        raise ConfigError(msg)
    rec: Recording | None = None
    if is_hold_table(p):
        holds = _table_holds(p, config)
    else:
        from phri_analysis.io import read_recording

        raw = read_recording(p, config, require=(sensors[0].name, "robot_pose"))
        rec = apply_calibration(raw, config, bias=False, payload=False)
        holds = holds_from_recording(rec, config)
    fit, diag = _static_fit(holds, config, rec, estimate_rotation, estimate_gravity)
    return Calibration(
        str(p), sensors[0].name, fit, holds, diag, calibration_snippet(fit, config, p.name)
    )
