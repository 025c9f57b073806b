"""Preprocessing benchmark: speed vs filterpy, accuracy vs truth, clock alignment.

(1) 30 s at 1 kHz: phri's vectorised RTS smoother against filterpy's
    KalmanFilter.batch_filter + rts_smoother loop, same model and prior, same
    channels; max state difference (relative) and speed ratio.  Target >= 50x,
    agreement <= 1e-6.
(2) RMS errors of omega, omega_dot and a against the simulator's truth at the
    paper's noise levels, causal and smoothed side by side.
(3) Recovery of a 7 ms pose-vs-wrench clock offset.  Target < 1 ms.

Run: .venv/bin/python benchmarks/bench_preprocess.py   (exit 1 when a target is missed)
"""

from __future__ import annotations

import sys
import time

import numpy as np
from filterpy.kalman import KalmanFilter
from filterpy.kalman import rts_smoother as filterpy_rts

from phri_analysis.config import paper_setup
from phri_analysis.preprocess import preprocess
from phri_analysis.preprocess.filtering import make_signal_filter
from phri_analysis.preprocess.kalman import gain_schedule, rts_smoother
from phri_analysis.preprocess.settings import PreprocessSettings


def bench_speed() -> bool:
    n = 30_001
    dt = 1e-3
    rng = np.random.default_rng(0)
    t = np.arange(n) * dt
    cfg = paper_setup()
    filt = make_signal_filter(PreprocessSettings(), cfg.sensors, dt_s=dt, n_samples=n)
    m = filt.model
    # three position channels, metres, with the encoder noise of the config
    z = np.stack(
        [0.1 * np.sin(2 * np.pi * f * t + ph) for f, ph in ((0.6, 0.0), (1.5, 1.0), (1.0, 2.0))],
        axis=1,
    )
    z = z + rng.standard_normal(z.shape) * cfg.sensors.pose_position_sigma_m
    t0 = time.perf_counter()
    ref = []
    for c in range(z.shape[1]):
        kf = KalmanFilter(dim_x=m.dim_x, dim_z=1)
        kf.F, kf.H, kf.Q, kf.R = m.F, m.H, m.Q, np.array([[m.R]])
        kf.x, kf.P = np.zeros((m.dim_x, 1)), m.P0.copy()
        mu, cov, _, _ = kf.batch_filter(z[:, c])
        xs, _, _, _ = filterpy_rts(mu, cov, [m.F] * n, [m.Q] * n)
        ref.append(xs[:, :, 0])
    t_filterpy = time.perf_counter() - t0
    reps = 5
    t0 = time.perf_counter()
    for _ in range(reps):
        ours = rts_smoother(z, m, schedule=gain_schedule(m, n))
    t_phri = (time.perf_counter() - t0) / reps
    worst = 0.0
    for c in range(z.shape[1]):
        for k in range(m.dim_x):
            scale = np.max(np.abs(ref[c][:, k]))
            worst = max(worst, float(np.max(np.abs(ours[:, k, c] - ref[c][:, k])) / scale))
    ratio = t_filterpy / t_phri
    wide = np.repeat(z, 10, axis=1)  # a trial's 30 channels
    t0 = time.perf_counter()
    rts_smoother(wide, m, schedule=gain_schedule(m, n))
    t_wide = time.perf_counter() - t0
    print("(1) RTS smoother, 30 s at 1 kHz, ca model, 3 channels (same model and prior)")
    print(f"    filterpy KalmanFilter.batch_filter + rts_smoother: {t_filterpy:8.3f} s")
    print(f"    phri rts_smoother (gains incl. transient computed): {t_phri:8.4f} s")
    print(f"    speed ratio {ratio:8.1f}x (target >= 50x); 30 channels: {t_wide:.3f} s")
    print(
        f"    max state difference, relative to each state's range: {worst:.2e} (target <= 1e-6)"
    )
    return ratio >= 50.0 and worst <= 1e-6


def bench_accuracy_and_alignment() -> bool:
    try:
        from phri_analysis.simulate import simulate_identification
    except ImportError:  # pragma: no cover - simulator missing
        print("(2)/(3) simulator not available: skipped")
        return False
    ok = True
    print("\n(2) RMS error against truth (norm over axes), simulator, paper noise levels, 30 s")
    print("    motion  mode       omega rad/s   omega_dot rad/s2   a m/s2      [truth RMS]")
    for motion in ("square", "smooth"):
        sim = simulate_identification(
            rng=np.random.default_rng(42), duration_s=30.0, motion=motion, clock_offset_s=0.0
        )
        tr = sim.truth
        rows = {}
        for mode in ("causal", "smoothed"):
            sig = preprocess(sim.recording, mode=mode, clock_offset_s=0.0)
            core = slice(500, -500)
            errs = []
            sizes = []
            for est, true in (
                (sig.omega, tr.omega_r),
                (sig.omega_dot, tr.omega_dot_r),
                (sig.a, tr.a_r),
            ):
                ref = np.stack([np.interp(sig.t_s, tr.t_s, true[:, i]) for i in range(3)], axis=1)
                errs.append(float(np.sqrt(np.mean(np.sum((est - ref) ** 2, axis=1)[core]))))
                sizes.append(float(np.sqrt(np.mean(np.sum(ref**2, axis=1)[core]))))
            rows[mode] = errs
            print(
                f"    {motion:7s} {mode:9s} {errs[0]:11.4g} {errs[1]:16.4g} {errs[2]:11.4g}"
                f"      [{sizes[0]:.3g}, {sizes[1]:.3g}, {sizes[2]:.3g}]"
            )
        better = all(s < c for s, c in zip(rows["smoothed"], rows["causal"], strict=True))
        ok = ok and better
        print(f"    smoothed better than causal on every signal: {better}")
    print("\n(3) clock offset recovery, 7 ms pose-vs-wrench offset inserted by the simulator")
    for motion in ("square", "smooth"):
        sim = simulate_identification(
            rng=np.random.default_rng(7), duration_s=30.0, motion=motion, clock_offset_s=0.007
        )
        t0 = time.perf_counter()
        sig = preprocess(sim.recording)
        dt = time.perf_counter() - t0
        err = abs(float(sig.log.clock_offset_s or 0.0) - 0.007)
        print(
            f"    {motion:7s} estimated {1e3 * (sig.log.clock_offset_s or 0):.4f} ms, "
            f"error {1e3 * err:.4f} ms (target < 1 ms); preprocess with search {dt:.2f} s"
        )
        ok = ok and err < 1e-3 and sig.log.clock_offset_source == "estimated"
    return ok


def main() -> int:
    ok_speed = bench_speed()
    ok_rest = bench_accuracy_and_alignment()
    ok = ok_speed and ok_rest
    print("\nall targets met" if ok else "\nTARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
