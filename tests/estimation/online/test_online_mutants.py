"""Tests that kill the surviving mutants of the online estimators (estimation/online/)
(issue 24, tools/mutation_2026-12-24.md).

Checked against independent computations: naive loops over the samples.
"""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.estimation.online import forgetting as F


def _naive_sandwich(Phi, N6, delta, P, at):  # type: ignore[no-untyped-def]
    """diag(P_k D_k P_k), D_k = δ_k² D_{k-1} + Φ_kᵀ N Φ_k, by a loop over samples."""
    D = np.zeros((10, 10))
    out = []
    want = set(at.tolist())
    for k in range(len(Phi)):
        D = delta[k] ** 2 * D + Phi[k].T @ N6 @ Phi[k]
        if k in want:
            i = at.tolist().index(k)
            out.append(np.diag(P[i] @ D @ P[i]))
    return np.array(out)


@pytest.mark.parametrize("cut", [0, 7, 29])
def test_the_sandwich_diagonal_is_the_forgetting_weighted_sum(cut: int) -> None:
    rng = np.random.default_rng(cut)
    n = 30
    Phi = rng.normal(size=(n, 6, 10))
    A = rng.normal(size=(6, 6))
    N6 = A @ A.T + np.eye(6)
    delta = np.where(np.arange(n) < cut, 0.9, 0.99)  # a forgetting factor that changes
    at = np.array([0, 5, 12, 29])
    B = rng.normal(size=(4, 10, 10))
    P = B @ np.transpose(B, (0, 2, 1))
    got = F._sandwich_diag(Phi, N6, delta, P, at)
    np.testing.assert_allclose(got, _naive_sandwich(Phi, N6, delta, P, at), rtol=1e-10)


def test_the_efra_and_paper_defaults() -> None:
    st = F.EFRASettings()
    assert (st.delta, st.p_max, st.p0, st.std_every) == (0.9998, 1e4, 1e4, 10)
    pr = F.PaperRLSSettings()
    assert pr.std_every == 10
    assert pr.p0 == F.PAPER_RLS.p0
    assert pr.schedule == F.PAPER_RLS.schedule


def _naive_noise_scale(E, dt, tau, lags, decay):  # type: ignore[no-untyped-def]
    """s²_k κ_k by loops: bias-corrected EWMAs of |e_k|²/6 and Σ_l w_l δ_k^l e_k·e_{k-l}/6."""
    n = len(E)
    a = np.exp(-dt / tau)
    L = min(lags, n - 1)
    w = [2.0 * (1.0 - lag / (L + 1.0)) for lag in range(1, L + 1)]
    out = np.empty(n)
    num_s = num_c = 0.0
    for k in range(n):
        lagged = sum(
            w[lag - 1] * decay[k] ** lag * float(E[k] @ E[k - lag])
            for lag in range(1, L + 1)
            if k - lag >= 0
        )
        num_s = a * num_s + (1 - a) * float(E[k] @ E[k]) / 6
        num_c = a * num_c + (1 - a) * lagged / 6
        norm = 1 - a ** (k + 1)
        s2, acov = num_s / norm, num_c / norm
        out[k] = s2 * max(1 + acov / s2, 0.25)
    return out


@pytest.mark.parametrize(("n", "lags"), [(12, 50), (40, 5), (3, 1)])
def test_the_noise_scale_is_the_causal_bartlett_sum(n: int, lags: int) -> None:
    # _common.noise_scale__mutmut_48: a series shorter than the lags sums n - 1 of them
    from phri_analysis.estimation.online._common import NoiseScale, noise_scale

    rng = np.random.default_rng(n)
    E = rng.normal(size=(n, 6)).cumsum(axis=0) * 0.3 + rng.normal(size=(n, 6))
    decay = np.where(np.arange(n) < n // 2, 0.97, 1.0)
    st = NoiseScale(tau_s=0.02, lags=lags)
    got = noise_scale(E, 1e-3, st, decay=decay)
    np.testing.assert_allclose(got, _naive_noise_scale(E, 1e-3, 0.02, lags, decay), rtol=1e-10)
    got1 = noise_scale(E, 1e-3, st)
    np.testing.assert_allclose(
        got1, _naive_noise_scale(E, 1e-3, 0.02, lags, np.ones(n)), rtol=1e-10
    )


# --- replay.py (tools/mutation_2026-12-25_kalman_replay.md) -------------------------------

_Q, _P0 = 1e-5, 1e-3  # a small prior variance: the loop agrees to rounding from sample 0
_PRIOR = np.array([2.0, 0.1, 0, 0, 0.2, 0, 0, 0.2, 0, 0.2])


def _small_signals(mode: str = "causal"):  # type: ignore[no-untyped-def]
    """A 400-sample noisy trial as TrialSignals (causal by default) and its true θ."""
    from phri_analysis.dynamics import regressor
    from phri_analysis.preprocess.signals import ProcessingLog, TrialSignals
    from tests.estimation.synth import body_theta, kinematics

    rng = np.random.default_rng(24)
    n = 400
    kin = kinematics(rng, n, case="full")
    theta = body_theta(rng)
    Phi = regressor(kin["a"], kin["g"], kin["omega"], kin["omega_dot"])
    y = np.einsum("nij,j->ni", Phi, theta)
    y = y + rng.normal(scale=[0.3, 0.3, 0.3, 0.03, 0.03, 0.03], size=y.shape)
    z3, z6 = np.zeros((n, 3)), np.zeros((n, 6))
    sig = TrialSignals(
        t_s=kin["t_s"],
        y=y,
        a=kin["a"],
        g=kin["g"],
        omega=kin["omega"],
        omega_dot=kin["omega_dot"],
        u_robot_r=z6,
        u_human_r=z6,
        f_human_w=z3,
        f_human_sensor=z3,
        p_w_r=z3,
        q_w_r_xyzw=np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        log=ProcessingLog(mode=mode),
    )
    return sig, theta


def _kalman_by_loop(pr, tau: float, lags: int):  # type: ignore[no-untyped-def]
    """θ and its standard error of the random-walk Kalman filter by the reference loops."""
    from tests.estimation.online import reference as ref

    th, pd = ref.kalman_loop(pr.Phi_w, pr.y_w, _PRIOR / pr.c, p0=_P0, q=_Q)
    e = pr.y_w - np.einsum("nij,nj->ni", pr.Phi_w, th)
    scale = ref.noise_scale_loop(e, pr.dt_s, tau, lags)
    return th * pr.c, np.sqrt(pd * scale[:, None]) * pr.c


def test_the_configs_noise_scale_and_method_table_reach_the_replay() -> None:
    # replay._noise__mutmut_4 (tau_s not read), replay_online__mutmut_31 (_noise(None)):
    # the config's [online] noise_tau_s and noise_lags give the standard errors, against
    # the per-sample Kalman loop and the noise-scale loop with those settings
    from phri_analysis.config import TrialConfig
    from phri_analysis.estimation.online import online_problem, replay_online

    sig, _ = _small_signals()
    pr = online_problem(sig.regressor(), sig.y, sig.t_s)
    cfg = TrialConfig.from_mapping(
        {
            "online": {
                "noise_tau_s": 0.05,
                "noise_lags": 3,
                "kalman": {"q": _Q, "p0": _P0, "update_every": 1},
            }
        }
    )
    tr = replay_online(pr, "kalman", config=cfg, prior_theta=_PRIOR)
    th, std = _kalman_by_loop(pr, 0.05, 3)
    np.testing.assert_allclose(tr.theta, th, rtol=1e-8, atol=1e-12 * np.abs(th).max())
    np.testing.assert_allclose(tr.theta_std, std, rtol=1e-8)
    # the defaults' scale (0.5 s, 50 lags) is another one: the check above can tell
    _, std_default = _kalman_by_loop(pr, 0.5, 50)
    assert np.max(np.abs(std_default / std - 1.0)) > 0.05


def test_a_method_without_its_table_in_the_config_takes_its_defaults() -> None:
    # _config_options__mutmut_6 (`methods.get(method)`: None for a method without a table)
    from phri_analysis.config import TrialConfig
    from phri_analysis.estimation.online import WindowSettings, online_problem, replay_online

    sig, _ = _small_signals()
    pr = online_problem(sig.regressor(), sig.y, sig.t_s)
    cfg = TrialConfig.from_mapping({"online": {"noise_lags": 3, "kalman": {"q": _Q}}})
    tr = replay_online(pr, "window", config=cfg)
    want = replay_online(pr, "window", config=cfg, settings=WindowSettings())
    assert tr.settings == {"window_s": 5.0, "update_every": 100, "p0": 1e4} == want.settings
    np.testing.assert_array_equal(tr.theta, want.theta)
    np.testing.assert_array_equal(tr.theta_std, want.theta_std)


def test_signals_are_weighted_by_the_configs_sensor_noise() -> None:
    # replay_online__mutmut_35, _37 (as_online_problem without the config): TrialSignals
    # are weighted by the config's sensor noise and carry its ω̇ noise, as their
    # online_problem built by hand with that config
    from dataclasses import replace

    from phri_analysis.config import paper_setup
    from phri_analysis.estimation.online import KalmanSettings, online_problem, replay_online
    from phri_analysis.estimation.online._common import omega_dot_noise_var

    sig, _ = _small_signals()
    base = paper_setup()
    cfg = replace(
        base,
        sensors=replace(
            base.sensors, force_sigma_n=1.5, torque_sigma_nm=0.01, pose_rotation_sigma_rad=1e-3
        ),
    )
    var = omega_dot_noise_var(cfg, float(np.median(np.diff(sig.t_s))), mode="causal")
    assert var > 0
    pr = online_problem(sig.regressor(), sig.y, sig.t_s, config=cfg, omega_dot_var=var)
    st = KalmanSettings(q=_Q, p0=_P0)
    for method, settings in (("kalman", st), ("consistent", None)):
        tr = replay_online(sig, method, config=cfg, settings=settings, prior_theta=_PRIOR)
        want = replay_online(pr, method, config=cfg, settings=settings, prior_theta=_PRIOR)
        np.testing.assert_array_equal(tr.theta, want.theta)
        np.testing.assert_array_equal(tr.theta_std, want.theta_std)
    # and the config's weights matter: the paper's sensor noise gives another trajectory
    other = replay_online(sig, "kalman", settings=st, prior_theta=_PRIOR)
    tr = replay_online(sig, "kalman", config=cfg, settings=st, prior_theta=_PRIOR)
    assert not np.allclose(other.theta, tr.theta, rtol=1e-3)


def test_the_trajectory_carries_the_settings_and_the_problems_times() -> None:
    # replay_online__mutmut_61 (settings None), _64 (the schedule kept in the settings)
    from dataclasses import asdict

    from phri_analysis.estimation.online import (
        KalmanSettings,
        PaperRLSSettings,
        online_problem,
        realisable,
        replay_online,
    )

    sig, _ = _small_signals()
    pr = online_problem(sig.regressor(), sig.y, sig.t_s)
    st = KalmanSettings(q=_Q, p0=_P0, update_every=4)
    tr = replay_online(pr, "kalman", settings=st, prior_theta=_PRIOR)
    assert tr.method == "kalman"
    assert tr.settings == asdict(st) == {"q": _Q, "p0": _P0, "update_every": 4}
    assert tr.update_every == 4
    np.testing.assert_array_equal(tr.realisable, realisable(tr.theta))
    np.testing.assert_array_equal(tr.t_s, pr.t_s)
    assert tr.t_s is not pr.t_s  # a copy: the trajectory does not alias the problem
    paper = replay_online(pr, "rls_paper", settings=PaperRLSSettings(std_every=5))
    assert paper.settings == {"p0": PaperRLSSettings().p0, "std_every": 5}


@pytest.mark.parametrize("shape", [(10, 1), (1, 10), (10,)])
def test_the_prior_is_any_array_of_ten_entries(shape: tuple[int, ...]) -> None:
    # replay_online__mutmut_41 (`reshape(None)`: a column prior broadcast against c)
    from phri_analysis.estimation.online import KalmanSettings, online_problem, replay_online

    sig, _ = _small_signals()
    pr = online_problem(sig.regressor(), sig.y, sig.t_s)
    st = KalmanSettings(q=_Q, p0=_P0, update_every=1)
    tr = replay_online(pr, "kalman", settings=st, prior_theta=_PRIOR.reshape(shape))
    th, std = _kalman_by_loop(pr, 0.5, 50)
    np.testing.assert_allclose(tr.theta, th, rtol=1e-8, atol=1e-12 * np.abs(th).max())
    np.testing.assert_allclose(tr.theta_std, std, rtol=1e-8)
    listed = replay_online(pr, "kalman", settings=st, prior_theta=_PRIOR.tolist())
    np.testing.assert_array_equal(listed.theta, tr.theta)


def test_the_replays_refusals_name_what_is_wrong() -> None:
    # replay_online__mutmut_4 (the list's separator), _28 (the wrong settings' type),
    # _18 (a config without a source is "config"), _20 (a TypeError's message names the
    # table); _config_options__mutmut_12 (schedule accepted), _13, _15, _19 (where, section)
    from phri_analysis.config import TrialConfig
    from phri_analysis.errors import ConfigError, EstimationError
    from phri_analysis.estimation.online import WindowSettings, online_problem, replay_online
    from phri_analysis.estimation.online.forgetting import PAPER_RLS

    sig, _ = _small_signals()
    pr = online_problem(sig.regressor(), sig.y, sig.t_s)
    names = "rls_paper, rls_efra, kalman, rtls, ekf_logchol, consistent, tagk, window"
    with pytest.raises(
        EstimationError, match=rf"^unknown online method 'nope'; expected one of {names}$"
    ):
        replay_online(pr, "nope")
    with pytest.raises(
        EstimationError, match=r"^kalman: settings must be a KalmanSettings, got WindowSettings$"
    ):
        replay_online(pr, "kalman", settings=WindowSettings())

    def cfg(table: dict, source: str | None = None) -> TrialConfig:  # type: ignore[type-arg]
        return TrialConfig.from_mapping({"online": {"kalman": table}}, source=source)

    known = "known: p0, q, update_every"
    with pytest.raises(
        ConfigError, match=rf"^config: unknown key\(s\) in \[online\.kalman\]: qq; {known}$"
    ):
        replay_online(pr, "kalman", config=cfg({"qq": 1.0}))
    with pytest.raises(
        ConfigError, match=rf"^lab\.toml: unknown key\(s\) in \[online\.kalman\]: qq; {known}$"
    ):
        replay_online(pr, "kalman", config=cfg({"qq": 1.0}, "lab.toml"))
    with pytest.raises(
        ConfigError, match=r"^config: \[online\.kalman\] q: expected a number >= 0"
    ):
        replay_online(pr, "kalman", config=cfg({"q": -1.0}))
    # a key that is not a string (a Python mapping, not TOML) is named by its table
    with pytest.raises(ConfigError, match=r"^config: \[online\.kalman\]: "):
        replay_online(pr, "kalman", config=cfg({1: 2.0}))
    # the paper's schedule is no config option (it is the paper's), even a valid one
    paper = TrialConfig.from_mapping({"online": {"rls_paper": {"schedule": PAPER_RLS.schedule}}})
    with pytest.raises(
        ConfigError,
        match=r"^config: unknown key\(s\) in \[online\.rls_paper\]: schedule; "
        r"known: p0, std_every$",
    ):
        replay_online(pr, "rls_paper", config=paper)


def test_the_replays_wall_time_is_within_the_calls() -> None:
    # replay_online__mutmut_60 (`perf_counter() + t0`): the replay's seconds are a
    # duration inside the call's own, not a clock reading
    import time

    from phri_analysis.estimation.online import KalmanSettings, online_problem, replay_online

    sig, _ = _small_signals()
    pr = online_problem(sig.regressor(), sig.y, sig.t_s)
    before = time.perf_counter()
    tr = replay_online(pr, "kalman", settings=KalmanSettings(q=_Q, p0=_P0))
    after = time.perf_counter()
    assert 0.0 < tr.seconds <= after - before
    assert tr.us_per_sample == pytest.approx(1e6 * tr.seconds / len(pr), rel=1e-12)
