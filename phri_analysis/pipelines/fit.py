"""One path from a file to a diagnosed fit: :func:`fit_trial` and :func:`calibrate`.

* :func:`fit_trial` — a recording (time series or static holds, chosen by the data
  or by ``options.static``) or a table of holds -> :class:`TrialFit`: the fit and its
  :class:`~phri_analysis.estimation.diagnosis.Diagnosis`.  ``phri estimate``,
  ``excitation``, ``online compare``, ``batch estimate``, ``study run`` and the demo
  all read and fit a trial through it (:func:`~phri_analysis.pipelines.read.open_trial`);
* :func:`calibrate` — a static set -> :class:`Calibration`: the fit and the
  ``[calibration]`` snippet (biases, payload) that later recordings get applied.

Above io, sources, preprocess and estimation; the CLI prints what these return.
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.config import EstimationOptions, TrialConfig
from phri_analysis.errors import ConfigError, ExcitationError
from phri_analysis.estimation.diagnosis import Diagnosis, diagnose_static
from phri_analysis.estimation.estimate import Estimate, resolve_require
from phri_analysis.estimation.static import (
    HoldSet,
    StaticFit,
    fit_static,
    gravity_snippet,
    holds_from_recording,
    holds_from_table,
    sensor_mounts,
    static_settings,
)
from phri_analysis.io.holds import HoldTable, is_hold_table, read_hold_table
from phri_analysis.preprocess.calibration import apply_calibration
from phri_analysis.recording import Recording

__all__ = [
    "FIT_STAGES",
    "Calibration",
    "TrialFit",
    "calibrate",
    "calibration_snippet",
    "fit_trial",
]

Array = NDArray[np.float64]

_NOT_ASSESSED = "not assessed: the model does not fit the data (see diagnosis)"


#: How far :func:`fit_trial` goes: ``fit`` (read, preprocess, estimate, diagnose),
#: ``signals`` (read and preprocess: ``phri excitation``, online compare), ``human``
#: (read and preprocess the human's force only: a study run without identification).
FIT_STAGES: tuple[str, ...] = ("fit", "signals", "human", "read")


@dataclass(frozen=True, eq=False)
class TrialFit:
    """A diagnosed fit of one recording or table.

    Parameters
    ----------
    source : str
        The recording or table.
    mode : str
        ``time series`` or ``static``; mode_reason : why (said to the user).
    estimate : Estimate or None
        The time-series fit (None for a static fit or below the ``fit`` stage).
    static : StaticFit or None
        The static fit; holds : the holds it fitted (static).
    diagnosis : Diagnosis or None
        The fit's diagnosis (None when ``options.diagnose`` is False or not fitted).
    preprocess_mode : str or None
        ``smoothed`` or ``causal`` (time series).
    signals : TrialSignals or None
        The preprocessed signals: the whole trial's, or for a long recording run in
        blocks the diagnosis window's.
    recording : Recording or None
        The recording as read (None for a table, or a recording run in blocks).
    options : EstimationOptions
        The options it was fitted with.
    prior : PriorFit or None
        The estimate with the object prior (``[object]``, ``--shape``, ``--bbox``).
    pose_warnings : tuple of str
        The pose source's report (joint values beyond the URDF's limits), for the
        CLI's ``warning:`` lines.
    """

    source: str
    mode: str
    mode_reason: str
    estimate: Estimate | None
    static: StaticFit | None
    holds: HoldSet | None
    diagnosis: Diagnosis | None
    preprocess_mode: str | None = None
    signals: Any = None
    recording: Recording | None = None
    options: EstimationOptions = field(default_factory=EstimationOptions)
    #: The prior-aware estimate (:class:`~phri_analysis.estimation.priors.PriorFit`)
    #: when an object prior was given; None otherwise.
    prior: Any = None
    pose_warnings: tuple[str, ...] = ()

    @property
    def mass_kg(self) -> float:
        """The mass of either fit (kg); NaN when nothing was fitted."""
        if self.static is not None:
            return float(self.static.mass_kg)
        return float(self.estimate.mass_kg) if self.estimate is not None else float("nan")

    @property
    def trusted(self) -> bool:
        """The diagnosis's verdict (True when not diagnosed)."""
        return self.diagnosis.trusted if self.diagnosis is not None else True

    def excitation_verdict(self) -> str:
        """The excitation verdict, never "all identifiable" for data the model does not fit."""
        if self.diagnosis is not None and self.diagnosis.problems:
            return _NOT_ASSESSED
        if self.static is not None:
            u = self.static.unidentifiable
            return "all parameters identifiable" if not u else "not identifiable: " + ", ".join(u)
        assert self.estimate is not None
        return self.estimate.excitation.verdict

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of ``phri estimate --json`` (plain types)."""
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
            "diagnosis_summary": self.diagnosis.to_dict() if self.diagnosis else None,
            "diagnosis": self.diagnosis.to_list() if self.diagnosis else [],
            **(
                {"prior": {**self.prior.to_dict(), "verdict": self.prior.verdict()}}
                if self.prior is not None
                else {}
            ),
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


def _joint_orientations(table: HoldTable, config: TrialConfig) -> tuple[Array, list[str]]:
    """R_w_r (K, 3, 3) of a joint-angle table by the URDF of ``[pose]`` (source = "joints"),
    and the limit report; a revolute value beyond ±2π or the URDF's limits (degrees in
    ``q1..qn``) raises RecordingError naming the column."""
    from phri_analysis.sources import pose_source_path
    from phri_analysis.sources.joints import check_joint_values, load_chain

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
    report = check_joint_values(
        table.joints, chain, table.joint_columns, table.source, strict=True
    )
    return np.asarray(chain.transforms(table.joints)[:, :3, :3], dtype=np.float64), report


def _table_holds(path: Path, config: TrialConfig) -> tuple[HoldSet, tuple[str, ...]]:
    sensors = config.wrench_sensors()
    if len(sensors) != 1:
        msg = (
            f"{path}: a table of holds holds one sensor's readings; the {config.setup_name()} "
            "has several (declare the one sensor in [ft_sensors])"
        )
        raise ConfigError(msg)
    table = read_hold_table(path)
    report: list[str] = []
    if table.orientation == "joints":
        R_w_r, report = _joint_orientations(table, config)
        table = replace(table, R_w_r=R_w_r)
    return holds_from_table(table, sensor=sensors[0].name), tuple(report)


def _check_static_require(fit: StaticFit, require: Collection[str] | str | None) -> None:
    wanted = resolve_require(require or None)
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


def fit_trial(
    path: str | os.PathLike[str],
    config: TrialConfig,
    options: EstimationOptions | None = None,
    *,
    command: str = "estimate",
    stage: str = "fit",
    prior: Any = None,
) -> TrialFit:
    """Read, preprocess, fit and diagnose one trial: the one path from a file to a fit.

    Parameters
    ----------
    path : str or PathLike
        A recording (file or folder) or a table of holds (CSV, one row per pose).
    config : TrialConfig
        The setup: pose source, ``[ft_sensors]``, ``[estimation]``, ...
    options : EstimationOptions, optional
        How to fit (default: ``EstimationOptions.from_config(config)``).  Static holds
        when ``options.static`` is True or (None) when the pose is still in enough
        holds, else a time series; a long recording runs in blocks when the options
        allow (:meth:`EstimationOptions.blocks_apply`).
    command : str
        What is run, named in a missing stream's error (``estimate``, ``study run``, ...).
    stage : str
        One of :data:`FIT_STAGES`: ``fit`` (default), ``signals`` (read and preprocess
        as a time series, no fit), ``human`` (the human's force only) or ``read`` (the
        recording as read, for a caller that preprocesses it its own way).
    prior : ObjectPrior, optional
        The object's shape prior (:func:`~phri_analysis.pipelines.prior.object_prior`,
        which merges ``--shape`` / ``--bbox`` into the config's); None: the config's
        ``[object]``, so every command (estimate, batch, study, demo) gets the same
        prior from the same config.  A time-series fit also gets the prior-aware
        estimate (``TrialFit.prior``; :func:`~phri_analysis.pipelines.prior.prior_of_fit`:
        its data corrected for the noise the pose's σ leaves on the accelerations);
        the fit itself is unchanged.  A static fit gets
        it too (:func:`~phri_analysis.pipelines.prior.apply_prior_static`): mass and CoM
        from the holds, the inertia from the prior alone (``TrialFit.prior.notes`` says
        so); a box-only prior is refused there (it gives no inertia).

    Returns
    -------
    TrialFit
    """
    from phri_analysis._blas import single_threaded_blas

    if stage not in FIT_STAGES:
        msg = f"fit_trial: stage must be one of {', '.join(FIT_STAGES)}, got {stage!r}"
        raise ConfigError(msg)
    opts = options if options is not None else EstimationOptions.from_config(config)
    if prior is None and stage == "fit" and config.obj.has_shape:
        from phri_analysis.pipelines.prior import object_prior

        # before the fit: a bad [object] is refused before minutes of preprocessing
        prior = object_prior(config)
    # one BLAS thread: the products are small (chunks of 2^15 rows, 10-19 columns) and
    # a second thread waits more than it works (60 s trial, load 2.5: 5.1-6.1 s -> 3.5-3.9 s)
    with single_threaded_blas():
        done = _fit_trial(Path(path), config, opts, command, stage)
    if prior is not None and done.estimate is not None:
        from phri_analysis.pipelines.prior import prior_of_fit

        # the accelerations' noise (the pose's σ through the filter) corrects the data
        pf = prior_of_fit(done.estimate, done.signals, config, prior)
        done = replace(done, prior=pf)
    elif prior is not None and done.static is not None:
        from phri_analysis.pipelines.prior import apply_prior_static

        # mass and CoM from the holds, the inertia from the prior alone (said in notes)
        done = replace(done, prior=apply_prior_static(done.static, prior))
    return done


def _fit_trial(
    p: Path, config: TrialConfig, opts: EstimationOptions, command: str, stage: str
) -> TrialFit:
    from phri_analysis.pipelines.read import open_trial

    if is_hold_table(p):
        if stage != "fit":
            msg = f"{p}: a table of holds has no time series for {command}; give a recording"
            raise ConfigError(msg)
        holds, report = _table_holds(p, config)
        fit, diag = _static_fit(holds, config, None, opts.estimate_rotation, opts.estimate_gravity)
        _check_static_require(fit, opts.require)
        return TrialFit(
            str(p),
            "static",
            "a table of holds",
            None,
            fit,
            holds,
            diag,
            options=opts,
            pose_warnings=report,
        )
    if stage != "fit":  # the whole trial's signals: no blocks, no static fit
        opts = opts.replace(blocks=False, static=False, diagnose=False)
    label = opts.method if stage == "fit" else ""
    with open_trial(p, config, opts, command=command, method_label=label) as data:
        if stage == "human":
            return _human(p, config, opts, data.whole())
        if stage == "read":
            reason = "time series: read only (not preprocessed)"
            return TrialFit(
                str(p),
                "time series",
                reason,
                None,
                None,
                None,
                None,
                recording=data.whole(),
                options=opts,
                pose_warnings=data.pose_warnings,
            )
        if opts.static is None:
            chosen = data.is_static(config)
            reason = (
                "static holds: the pose is still in holds covering most of the recording "
                "(chosen from the data; --no-static for a time-series fit)"
                if chosen
                else "time series: the pose moves (not a set of static holds)"
            )
        else:
            chosen = opts.static
            reason = "static holds (--static)" if chosen else "time series (--no-static)"
        if chosen:
            calibrated = apply_calibration(data.whole(), config)
            holds = holds_from_recording(calibrated, config, static_settings(config))
            fit, diag = _static_fit(
                holds, config, calibrated, opts.estimate_rotation, opts.estimate_gravity
            )
            _check_static_require(fit, opts.require)
            return TrialFit(
                str(p),
                "static",
                reason,
                None,
                fit,
                holds,
                diag,
                recording=calibrated,
                options=opts,
                pose_warnings=data.pose_warnings,
            )
        done = data.fit_series(config, opts, source=str(p), estimate=stage == "fit")
        # from the reading, not the fit: in blocks the fit holds no recording
        report = data.pose_warnings
    if done.recording is None:  # in blocks: fit_spill says how
        reason = done.reason
    return TrialFit(
        str(p),
        "time series",
        reason,
        done.estimate,
        None,
        None,
        done.diagnosis,
        preprocess_mode=done.mode,
        signals=done.signals,
        recording=done.recording,
        options=opts,
        pose_warnings=report,
    )


def _human(p: Path, config: TrialConfig, opts: EstimationOptions, rec: Recording) -> TrialFit:
    """The human's force preprocessed (a study without identification)."""
    from phri_analysis.preprocess import preprocess_human_force

    signals = preprocess_human_force(rec, config, mode=opts.mode)
    return TrialFit(
        str(p),
        "time series",
        "the human's force only (no identification)",
        None,
        None,
        None,
        None,
        preprocess_mode=opts.mode,
        signals=signals,
        recording=rec,
        options=opts,
    )


@dataclass(frozen=True, eq=False)
class Calibration:
    """A static calibration: the fit, its diagnosis and the ``[calibration]`` snippet.

    Parameters
    ----------
    source : the static set; sensor : the sensor's stream name; fit : the static fit;
    holds : the holds fitted; diagnosis : its diagnosis; snippet : the TOML lines;
    pose_warnings : the pose source's limit report (joint values beyond the URDF's).
    """

    source: str
    sensor: str
    fit: StaticFit
    holds: HoldSet
    diagnosis: Diagnosis
    snippet: str
    pose_warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of ``phri calibrate --json`` (plain types)."""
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
    """The ``[calibration]`` lines (and a new mounting when it was estimated, and
    ``[static] gravity_w`` when the gravity direction was fitted or is not -z).

    Parameters
    ----------
    fit : a one-sensor static fit; config : its setup; source : named in the comment.

    Returns
    -------
    str
        TOML text ending in a newline.
    """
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
    g_default = np.array([0.0, 0.0, -1.0])
    if fit.gravity_deg is not None or np.max(np.abs(fit.gravity_w - g_default)) > 1e-9:
        # the direction fitted (or configured) goes with the payload it was fitted with:
        # later fits, static and time series, take [static] gravity_w (issue 21.3)
        g = gravity_snippet(fit) or "[static]\ngravity_w = [{}]".format(
            ", ".join(f"{float(v):.9g}" for v in fit.gravity_w)
        )
        how = "fitted" if fit.gravity_deg is not None else "configured"
        lines += ["", f"# the gravity direction in w ({how}); time-series fits take it too"]
        lines += g.splitlines()
    return "\n".join(lines) + "\n"


def calibrate(
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    estimate_rotation: bool | None = None,
    estimate_gravity: bool | None = None,
) -> Calibration:
    """Fit a static set (recording or table of holds) of a one-sensor setup and write
    the ``[calibration]`` snippet.

    Biases and payload already in the config are not applied (they are what is
    measured); ``invert_pose`` is.  The recording is read as :func:`fit_trial` reads it
    (:func:`~phri_analysis.pipelines.read.open_trial`: the pose source, ``[ft_sensors]``).

    Parameters
    ----------
    path : str or PathLike
        A recording of static holds or a table of holds.
    config : TrialConfig
        A one-sensor setup.
    estimate_rotation, estimate_gravity : bool
        Also fit the sensor's mounting rotation / the gravity direction.

    Returns
    -------
    Calibration
    """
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
    report: tuple[str, ...] = ()
    if is_hold_table(p):
        holds, report = _table_holds(p, config)
    else:
        from phri_analysis.pipelines.read import open_trial

        opts = EstimationOptions.from_config(config, {"static": True})
        with open_trial(p, config, opts, command="calibrate", method_label="") as data:
            raw = data.whole()
            report = data.pose_warnings
        rec = apply_calibration(raw, config, bias=False, payload=False)
        holds = holds_from_recording(rec, config)
    fit, diag = _static_fit(holds, config, rec, estimate_rotation, estimate_gravity)
    return Calibration(
        str(p),
        sensors[0].name,
        fit,
        holds,
        diag,
        calibration_snippet(fit, config, p.name),
        pose_warnings=report,
    )
