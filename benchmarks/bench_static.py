"""Benchmark: static calibration sets, the static fit beside the time-series fit of them.

Each seed simulates a static set on the wrist setup (``phri_analysis.simulate.static``:
7 orientations of a ≈1.1 kg payload, 3 s holds with 2 s moves between, ATI-like noise
and a random bias of ±2 N / ±0.1 N m) and fits it four ways:

* ``static``       — hold detection, hold means, the gravity model (estimation/static.py);
* ``static table`` — the same set as a table of holds (the simulator's true windows);
* ``static +rot``  — with the sensor mounted 2.5° off the config, ``estimate_rotation``;
* ``time series``  — the baseline: preprocess + ``estimate`` (wls, with offsets);
* ``... b2b``      — the same set with the holds back to back (the moves cut out and the
  stamps closed up, as a logger that records only at the holds): static and time series.

Targets (issue 12): static mass < 0.2 %, CoM < 1 mm, rms of error/std of mass, CoM and
biases within 0.5–2 over the seeds, ≥ 85 % of biases within 2σ, mounting rotation
< 0.2°.  The time-series row is the baseline, printed beside, not a target.
``--seeds N`` (default 10), ``--quick`` (3 seeds).  Exit 1 on a miss.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

MASS_PCT, COM_MM, ROT_DEG = 0.2, 1.0, 0.2


def fits(seed: int) -> dict[str, dict[str, float]]:
    from phri_analysis.estimation import estimate
    from phri_analysis.estimation.static import (
        fit_static,
        holds_from_recording,
        holds_from_table,
        sensor_mounts,
    )
    from phri_analysis.io.holds import HoldTable
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate.setups import wrist_config
    from phri_analysis.simulate.static import (
        StaticSetOptions,
        hold_table_of,
        simulate_static_set,
    )

    cfg = wrist_config()
    sim = simulate_static_set(rng=np.random.default_rng(seed), config=cfg)
    tr = sim.truth
    out: dict[str, dict[str, float]] = {}

    def static_row(fit, dt: float) -> dict[str, float]:
        z_b = (fit.bias - tr.sensor_offsets_robot) / fit.bias_std
        return {
            "dm": 100 * abs(fit.mass_kg - tr.mass_kg) / tr.mass_kg,
            "dc": 1000 * float(np.max(np.abs(fit.com_r_m - tr.body.com_m))),
            "z_m": (fit.mass_kg - tr.mass_kg) / fit.mass_std_kg,
            "z_c": list((fit.com_r_m - tr.body.com_m) / fit.com_r_std_m),
            "z_b": list(z_b),
            "s": dt,
        }

    t0 = time.perf_counter()
    holds = holds_from_recording(sim.recording, cfg)
    fit = fit_static(holds, sensor_mounts(cfg, holds.sensors), config=cfg)
    out["static"] = static_row(fit, time.perf_counter() - t0)
    wrench, R, n = hold_table_of(sim)
    t0 = time.perf_counter()
    table = HoldTable(wrench, R, None, n, tuple(map(str, range(len(n)))), "matrix", "sim")
    th = holds_from_table(table, sensor=holds.sensors[0])
    fit_t = fit_static(th, sensor_mounts(cfg, th.sensors), config=cfg)
    out["static table"] = static_row(fit_t, time.perf_counter() - t0)
    R_err = Rotation.from_rotvec(np.radians([1.5, -1.0, 1.7]))
    sim_r = simulate_static_set(
        rng=np.random.default_rng(seed),
        config=cfg,
        options=StaticSetOptions(R_s_err=tuple(map(tuple, R_err.as_matrix()))),
    )
    t0 = time.perf_counter()
    hr = holds_from_recording(sim_r.recording, cfg)
    fit_r = fit_static(hr, sensor_mounts(cfg, hr.sensors), config=cfg, estimate_rotation=True)
    row = static_row(fit_r, time.perf_counter() - t0)
    true_R = np.array(sim_r.truth.extra["R_r_s"])
    row["rot"] = float(np.degrees(Rotation.from_matrix(fit_r.R_r_s.T @ true_R).magnitude()))
    out["static +rot"] = row

    def series_row(rec) -> dict[str, float]:
        t0 = time.perf_counter()
        est = estimate(preprocess(rec, cfg), config=cfg, offsets=True)
        return {
            "dm": 100 * abs(est.mass_kg - tr.mass_kg) / tr.mass_kg,
            "dc": 1000 * float(np.max(np.abs(est.com_m - tr.body.com_m))),
            "z_m": (est.mass_kg - tr.mass_kg) / est.mass_std_kg,
            "z_c": list((est.com_m - tr.body.com_m) / est.com_std_m),
            "s": time.perf_counter() - t0,
        }

    out["time series"] = series_row(sim.recording)
    b2b = back_to_back(sim)
    t0 = time.perf_counter()
    hb = holds_from_recording(b2b, cfg)
    fit_b = fit_static(hb, sensor_mounts(cfg, hb.sensors), config=cfg)
    out["static b2b"] = static_row(fit_b, time.perf_counter() - t0)
    out["series b2b"] = series_row(b2b)
    return out


def back_to_back(sim):
    """The recording with only the holds' samples, stamps closed up (one sample apart)."""
    rec = sim.recording

    w = rec[str(sim.truth.extra["sensor"])]
    t = (w.stamp_ns - w.stamp_ns[0]) * 1e-9
    keep = np.zeros(len(t), dtype=bool)
    for a, b in sim.truth.extra["hold_windows_s"]:
        keep |= (t >= a) & (t <= b)
    keep_ns = w.stamp_ns[0] + np.arange(int(keep.sum()), dtype=np.int64) * int(
        np.median(np.diff(w.stamp_ns))
    )
    p = rec["robot_pose"]
    return rec.with_streams(
        **{
            w_name: rec[w_name].with_values(stamp_ns=keep_ns, values=rec[w_name].values[keep])
            for w_name in (str(sim.truth.extra["sensor"]),)
        },
        robot_pose=p.with_values(stamp_ns=keep_ns, values=p.values[keep]),
    )


def _rms(x: list[float]) -> float:
    a = np.asarray(x, dtype=np.float64)
    return float(np.sqrt(np.mean(a[np.isfinite(a)] ** 2))) if np.any(np.isfinite(a)) else np.nan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    seeds = list(range(3 if args.quick else max(1, args.seeds)))
    t0 = time.perf_counter()
    rows: dict[str, list[dict[str, float]]] = {}
    for seed in seeds:
        for name, r in fits(seed).items():
            rows.setdefault(name, []).append(r)
    print(
        f"{len(seeds)} simulated static sets (wrist setup, 7 orientations, 1.1 kg, ATI noise, "
        "random bias)"
    )
    print(
        f"{'fit':13s} {'worst dm %':>10s} {'worst dc mm':>11s} {'rms z m':>8s} {'rms z c':>8s} "
        f"{'rms z b':>8s} {'b in 2σ':>8s} {'rot °':>7s} {'fit s':>6s}  ok"
    )
    missed = []
    for name, rs in rows.items():
        dm = max(r["dm"] for r in rs)
        dc = max(r["dc"] for r in rs)
        zm = _rms([r["z_m"] for r in rs])
        zc = _rms([z for r in rs for z in r["z_c"]])
        zb_all = [z for r in rs for z in r.get("z_b", [])]
        zb = _rms(zb_all) if zb_all else float("nan")
        within = float(np.mean(np.abs(zb_all) < 2)) if zb_all else float("nan")
        rot = max((r["rot"] for r in rs if "rot" in r), default=float("nan"))
        fit_s = min(r["s"] for r in rs)
        if name in ("time series", "series b2b"):
            ok_txt = "(baseline)"
        else:
            ok = (
                dm < MASS_PCT
                and dc < COM_MM
                and all(0.5 < v < 2.0 for v in (zm, zc, zb))
                and within >= 0.85
                and (np.isnan(rot) or rot < ROT_DEG)
            )
            ok_txt = "yes" if ok else "MISSED"
            if not ok:
                missed.append(name)
        print(
            f"{name:13s} {dm:10.4f} {dc:11.4f} {zm:8.2f} {zc:8.2f} {zb:8.2f} {within:8.2f} "
            f"{rot:7.4f} {fit_s:6.2f}  {ok_txt}"
        )
    print(
        f"targets: dm < {MASS_PCT} %, dc < {COM_MM} mm, rms z in 0.5-2, ≥ 85 % of biases "
        f"within 2σ, rotation < {ROT_DEG}°"
    )
    print(f"(benchmark wall time {time.perf_counter() - t0:.0f} s; the machine is shared)")
    if missed:
        print("TARGETS MISSED: " + ", ".join(missed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
