"""The batch estimators in chunks: sums over samples instead of the stacked regressor.

Every entry of Φ (18) is linear in twelve kinematic features per sample,
``f = [a - g, ω̇, ω_x², ω_xω_y, ω_xω_z, ω_y², ω_yω_z, ω_z²]`` (and a constant
one for the offsets of ``[Φ, I₆]``): ``Φ_k = Σ_m f_km B_m`` with fixed 6 × p
matrices ``B_m``.  So what OLS, WLS (with its residual weights and Huber
weights), the consistent fit and their sandwich need — ``H = Σ s Φᵀ W Φ``,
``Σ s Φᵀ W e``, the residual covariance, the scores' batch means (the HAC
term), the residual autocorrelation for the batch length, the excitation
information — are sums over samples of products of ``f`` and ``y``, taken chunk
by chunk.  Memory: the (N, 6, p) regressor is never formed; what grows with N
is one float per sample (the robust weights, whose median the Huber step needs).
The results equal :mod:`phri_analysis.estimation.batch` on the whole arrays to
rounding (tests: 1e-9 with chunk sizes that do not divide N).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from phri_analysis.dynamics import FEATURE_BASIS, regressor_features
from phri_analysis.errors import EstimationError
from phri_analysis.estimation._common import (
    Identifiability,
    column_scale,
    parameter_names,
)
from phri_analysis.estimation.batch import (
    HUBER_K,
    BatchFit,
    _warnings,
    _weights,
    _whitener,
    consistent_solution,
    identifiable_subspace,
)

__all__ = [
    "DEFAULT_CHUNK_SAMPLES",
    "FEATURE_BASIS",
    "ChunkedProblem",
    "chunked_information",
    "fit_chunked",
    "regressor_features",
]

Array = NDArray[np.float64]

#: Samples per chunk (a few MB of features).
DEFAULT_CHUNK_SAMPLES = 1 << 15


@dataclass(frozen=True, eq=False)
class ChunkedProblem:
    """A recording's kinematics and wrench for the chunked estimators.

    a, g, omega, omega_dot : (N, 3); y : (N, 6) — as in :class:`TrialSignals`;
    chunk : samples per chunk; offsets : the model ``[Φ, I₆]``;
    floors : axes zeroed for the excitation regressor (``a_x``, ``omega_y``, ...).
    """

    a: Array
    g: Array
    omega: Array
    omega_dot: Array
    y: Array
    chunk: int = DEFAULT_CHUNK_SAMPLES
    offsets: bool = False

    @property
    def n(self) -> int:
        return int(self.y.shape[0])

    @property
    def p(self) -> int:
        return 16 if self.offsets else 10

    def basis(self) -> Array:
        """B (q, 6, p) scaled by the column scale (θ_s = θ / c)."""
        B = FEATURE_BASIS
        if self.offsets:  # [Φ, I₆]: a constant feature carries the offsets
            B = np.zeros((13, 6, 16))
            B[:12, :, :10] = FEATURE_BASIS
            B[12, :, 10:] = np.eye(6)
        return np.asarray(B * column_scale(self.p))

    def chunks(self, *, zero: tuple[str, ...] = ()) -> Iterator[tuple[slice, Array, Array]]:
        """(slice, features (n_c, q), y (n_c, 6)) per chunk; ``zero`` axes removed."""
        for i0 in range(0, self.n, self.chunk):
            sl = slice(i0, min(self.n, i0 + self.chunk))
            a, w, wd = self.a[sl], self.omega[sl], self.omega_dot[sl]
            if zero:
                a, w, wd = a.copy(), w.copy(), wd.copy()
                for name in zero:
                    k = "xyz".index(name[-1])
                    if name.startswith("omega"):
                        w[:, k] = 0.0
                        wd[:, k] = 0.0
                    else:
                        a[:, k] = 0.0
            F = regressor_features(a, self.g[sl], w, wd)
            if self.offsets:
                F = np.column_stack([F, np.ones(len(F))])
            yield sl, F, np.asarray(self.y[sl], dtype=np.float64)


def _quad(Gm: Array, B: Array, W: Array) -> Array:
    """Σ_{m,m'} Gm[m,m'] B_mᵀ W B_m' (p, p)."""
    WB = np.einsum("ij,mjp->mip", W, B)
    return np.asarray(np.einsum("mn,mip,niq->pq", Gm, B, WB))


class _Passes:
    """The sums of the batch estimators, each one pass over the chunks."""

    def __init__(self, prob: ChunkedProblem) -> None:
        self.prob = prob
        self.B = prob.basis()
        q, _, p = self.B.shape
        self.Bmat = self.B.reshape(q * 6, p)

    def pred(self, F: Array, theta_s: Array) -> Array:
        return np.asarray(F @ np.einsum("mip,p->mi", self.B, theta_s))

    def gram(self, s: Array | None, zero: tuple[str, ...] = ()) -> Array:
        q = self.B.shape[0]
        out = np.zeros((q, q))
        for sl, F, _ in self.prob.chunks(zero=zero):
            Fs = F if s is None else F * s[sl, None]
            out += Fs.T @ F
        return out

    def rhs(self, W: Array, s: Array, theta_s: Array | None) -> Array:
        """Σ s Φ_sᵀ W e with e = y - Φ_s θ_s (y itself when θ_s is None)."""
        q = self.B.shape[0]
        X = np.zeros((q, 6))
        for sl, F, Y in self.prob.chunks():
            E = Y if theta_s is None else Y - self.pred(F, theta_s)
            X += (F * s[sl, None]).T @ E
        return np.asarray(np.einsum("mip,ij,mj->p", self.B, W, X))

    def each_residual(self, theta_s: Array) -> Iterator[tuple[slice, Array, Array]]:
        for sl, F, Y in self.prob.chunks():
            yield sl, F, Y - self.pred(F, theta_s)


@dataclass(frozen=True, eq=False)
class _State:
    W: Array
    s: Array
    H: Array
    V1: Array
    ident: Identifiability


def _restricted_inverse(H: Array, V1: Array) -> Array:
    Hr = V1.T @ H @ V1
    try:
        Hr_inv = np.linalg.inv(Hr)
    except np.linalg.LinAlgError as err:
        msg = "the weighted normal equations are singular"
        raise EstimationError(msg) from err
    return np.asarray(V1 @ Hr_inv @ V1.T)


def _state(ps: _Passes, W: Array, s: Array, ident_info: Array, rtol: float) -> _State:
    n, p = ps.prob.n, ps.prob.p
    H = _quad(ps.gram(s), ps.B, W)
    G = np.asarray(ident_info, dtype=np.float64) * n
    if G.shape != (p, p):
        msg = f"ident_info: expected shape ({p}, {p}), got {G.shape}"
        raise EstimationError(msg)
    ident, V1 = identifiable_subspace(G, n, rtol)
    return _State(W, s, 0.5 * (H + H.T), V1, ident)


def _ls_solve(ps: _Passes, st: _State, Hi: Array) -> Array:
    theta_s = Hi @ ps.rhs(st.W, st.s, None)
    for _ in range(2):  # iterative refinement, as batch._ls_solve
        theta_s = theta_s + Hi @ ps.rhs(st.W, st.s, theta_s)
    return np.asarray(theta_s)


def _channel_weights(ps: _Passes, theta_s: Array, s: Array, y_ms: float) -> Array:
    """batch._channel_weights from the weighted residual covariance (one pass)."""
    C = np.zeros((6, 6))
    for sl, _, E in ps.each_residual(theta_s):
        C += (s[sl, None] * E).T @ E
    C = C / max(float(np.sum(s)), 1e-300)
    C = 0.5 * (C + C.T)
    var = np.diag(C)
    if float(np.max(var)) <= 1e-24 * (y_ms + 1e-300):
        return np.eye(6)
    floor = 1e-6 * float(np.max(var))
    d = np.sqrt(np.maximum(var, floor))
    R = C / np.outer(d, d)
    lam, V = np.linalg.eigh(R)
    R = (V * np.maximum(lam, 1e-6)) @ V.T
    return np.asarray(np.linalg.inv(R) / np.outer(d, d))


def _huber(ps: _Passes, theta_s: Array, W: Array) -> Array:
    Wh = _whitener(W)
    r = np.empty(ps.prob.n)
    for sl, _, E in ps.each_residual(theta_s):
        r[sl] = np.sqrt(np.mean((E @ Wh.T) ** 2, axis=1))
    med = float(np.median(r))
    if not med > 0:
        return np.ones(ps.prob.n)
    return np.asarray(np.minimum(1.0, HUBER_K / np.maximum(r / med, 1e-300)))


def _acf(ps: _Passes, theta_s: Array, Wh: Array, mean: Array, n_lags: int) -> Array:
    """Σ_k E_k E_{k+l} (l < n_lags) of the centred whitened residuals, chunk by chunk.

    A chunk is added once the ``n_lags - 1`` samples after it are in (they may
    span several later chunks), so lags cross the chunk borders exactly.
    """
    out = np.zeros((n_lags, 6))
    heads: list[Array] = []
    for _sl, _, E in ps.each_residual(theta_s):
        heads.append(E @ Wh.T - mean)
        while len(heads) > 1 and sum(len(h) for h in heads[1:]) >= n_lags - 1:
            _acf_add(out, heads[0], np.concatenate(heads[1:])[: n_lags - 1])
            heads.pop(0)
    while heads:
        rest = np.concatenate(heads[1:]) if len(heads) > 1 else heads[0][:0]
        _acf_add(out, heads[0], rest[: n_lags - 1])
        heads.pop(0)
    return out


def _acf_add(out: Array, x: Array, after: Array) -> None:
    """Add Σ_k x_k z_{k+l} for k over ``x``, z = [x, after], lags l < len(out)."""
    n_lags = out.shape[0]
    z = np.concatenate([x, after])
    nfft = 1 << int(np.ceil(np.log2(len(x) + len(z) + 1)))
    fx = np.fft.rfft(x, n=nfft, axis=0)
    fz = np.fft.rfft(z, n=nfft, axis=0)
    c = np.fft.irfft(np.conj(fx) * fz, n=nfft, axis=0)
    m = min(n_lags, len(z))
    out[:m] += c[:m]


def _window(
    ps: _Passes, theta_s: Array, W: Array, *, factor: float = 3.0, max_fraction: float = 0.05
) -> int:
    """batch.correlation_window of the whitened residuals, from chunked autocorrelations."""
    n = ps.prob.n
    if n < 8:
        return 1
    Wh = _whitener(W)
    tot = np.zeros(6)
    for _, _, E in ps.each_residual(theta_s):
        tot += (E @ Wh.T).sum(axis=0)
    mean = tot / n
    max_lag = max(1, int(max_fraction * n))
    n_lags = min(max_lag + 1, 257, n)
    while True:
        acf = _acf(ps, theta_s, Wh, mean, n_lags)
        var = acf[0]
        ok = var > 0
        if not np.any(ok):
            return 1
        rho = acf[:, ok] / var[ok]
        tau, complete = 1.0, True
        for j in range(rho.shape[1]):
            r = rho[1 : max_lag + 1, j]
            below = np.flatnonzero(r < 0.05)
            if not below.size and n_lags <= max_lag:
                complete = False
                break
            m = int(below[0]) if below.size else r.shape[0]
            tau = max(tau, 1.0 + 2.0 * float(np.sum(r[:m])))
        if complete:
            return int(min(max_lag, max(1, np.ceil(factor * tau)))) if tau > 1.5 else 1
        n_lags = min(max_lag + 1, 4 * n_lags)


def _sandwich(
    ps: _Passes,
    theta_s: Array,
    W: Array,
    s: Array,
    Hi: Array,
    L: int,
    k: int,
    project: Array | None = None,
) -> Array:
    """batch.sandwich_covariance from chunked scores (``project``: scores @ Js)."""
    n = ps.prob.n
    L = int(max(1, min(L, n)))
    p = Hi.shape[0]
    S = np.zeros((p, p))
    tail = np.zeros((1, p))
    rows = 0
    for sl, F, E in ps.each_residual(theta_s):
        we = (E @ W) * s[sl, None]
        g = (F[:, :, None] * we[:, None, :]).reshape(len(F), -1) @ ps.Bmat
        if project is not None:
            g = g @ project
        if L == 1:
            S += g.T @ g
            continue
        Gc = tail[-1] + np.cumsum(g, axis=0)
        Gall = np.concatenate([tail, Gc])
        if len(Gall) > L:
            Bw = Gall[L:] - Gall[:-L]
            S += Bw.T @ Bw
            rows += len(Bw)
        tail = Gall[-L:]
    if L > 1:
        S *= (n / L) / rows
    dof = max(6 * n - k, 1)
    S *= 6 * n / dof
    cov = Hi @ S @ Hi
    return np.asarray(0.5 * (cov + cov.T))


def _finish(
    method: str,
    ps: _Passes,
    st: _State,
    theta_s: Array,
    cov_s: Array,
    window: int,
    extra: tuple[str, ...],
) -> BatchFit:
    c = column_scale(ps.prob.p)
    theta = theta_s * c
    cov = cov_s * np.outer(c, c)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    names = parameter_names(theta.shape[0])
    involved = [nm in st.ident.unidentifiable for nm in names] | (st.ident.null_fraction > 0.01)
    std = np.where(involved, np.inf, std)
    sq = np.zeros(6)
    for _, _, E in ps.each_residual(theta_s):
        sq += np.sum(E**2, axis=0)
    rms = np.sqrt(sq / ps.prob.n)
    warns = _warnings(st.ident, theta.shape[0] == 16) + extra
    robust = None if np.all(st.s == 1.0) else st.s.copy()
    return BatchFit(
        method, theta, cov, std, st.W.copy(), rms, ps.prob.n, window, st.ident, warns, robust
    )


def _robust_note(s: Array) -> tuple[str, ...]:
    frac = float(np.mean(s < 0.5))
    if frac > 0.01:
        return (
            f"{100 * frac:.1f}% of the samples have residuals far above the rest and were "
            "down-weighted (robust Huber weights): transients, contacts or model errors",
        )
    return ()


def fit_chunked(
    prob: ChunkedProblem,
    *,
    method: str = "wls",
    weights: Array | None = None,
    rtol: float,
    window: int | None = None,
    ident_info: Array,
    robust: bool = True,
    iterations: int = 3,
    regularization: float = 1e-6,
) -> BatchFit:
    """``ols``, ``wls`` or ``consistent`` as :func:`batch.fit_batch`, in chunks.

    ident_info : (p, p) the scaled information that decides identifiability
    (as ``fit_batch``'s ``ident_info``; required here).
    """
    if method not in ("ols", "wls", "consistent"):
        msg = f"chunked estimation: method {method!r} is not available (ols, wls, consistent)"
        raise EstimationError(msg)
    n, p = prob.n, prob.p
    if n < p:
        msg = f"estimation needs at least as many samples as parameters ({p}), got {n} samples"
        raise EstimationError(msg)
    ps = _Passes(prob)
    ones = np.ones(n)
    W = _weights(None if method == "ols" else weights)
    st = _state(ps, W, ones, ident_info, rtol)
    if method != "ols" and (weights is None or robust):
        y_ms = float(sum(np.sum(Y**2) for _, _, Y in prob.chunks())) / (6 * n)
        for _ in range(max(1, iterations)):
            theta_s = _ls_solve(ps, st, _restricted_inverse(st.H, st.V1))
            w = st.W if weights is not None else _channel_weights(ps, theta_s, st.s, y_ms)
            s = _huber(ps, theta_s, w) if robust else ones
            st = _state(ps, w, s, ident_info, rtol)
    Hi = _restricted_inverse(st.H, st.V1)
    theta_s = _ls_solve(ps, st, Hi)
    L = window if window is not None else _window(ps, theta_s, st.W)
    cov_s = _sandwich(ps, theta_s, st.W, st.s, Hi, L, st.V1.shape[1])
    notes = () if method == "ols" else _robust_note(st.s)
    lin = _finish("ols" if method == "ols" else "wls", ps, st, theta_s, cov_s, L, notes)
    if method != "consistent":
        return lin
    cs = consistent_solution(
        st.H, st.ident, column_scale(p), lin.theta, prob.offsets, regularization
    )
    cov_x = _sandwich(ps, cs.theta_s, st.W, st.s, cs.Hx_inv, L, p, project=cs.Js)
    cov_s = cs.Js @ cov_x @ cs.Js.T
    notes = _robust_note(st.s)
    if not cs.success:
        notes += (f"physically consistent fit: the optimiser stopped early ({cs.message})",)
    return _finish("consistent", ps, st, cs.theta_s, cov_s, L, notes)


def chunked_information(
    prob: ChunkedProblem,
    *,
    rotation_floor_rad_s: float,
    acceleration_floor_m_s2: float,
) -> tuple[Array, tuple[str, ...]]:
    """:func:`excitation.scaled_information` of :func:`excitation.excitation_regressor`.

    Returns the mean scaled information (p, p) of the regressor with the
    sub-floor axes removed, and those axes (``omega_x``, ``a_z``, ...).
    """
    n = prob.n
    w2 = np.zeros(3)
    a2 = np.zeros(3)
    for i0 in range(0, n, prob.chunk):
        sl = slice(i0, min(n, i0 + prob.chunk))
        w2 += np.sum(np.asarray(prob.omega[sl]) ** 2, axis=0)
        a2 += np.sum(np.asarray(prob.a[sl]) ** 2, axis=0)
    w_rms = np.sqrt(w2 / n) if n else np.zeros(3)
    a_rms = np.sqrt(a2 / n) if n else np.zeros(3)
    below: list[str] = []
    for k, ax in enumerate("xyz"):
        if w_rms[k] < rotation_floor_rad_s:
            below.append(f"omega_{ax}")
        if a_rms[k] < acceleration_floor_m_s2:
            below.append(f"a_{ax}")
    ps = _Passes(prob)
    info = _quad(ps.gram(None, zero=tuple(below)), ps.B, np.eye(6)) / max(n, 1)
    return np.asarray(info), tuple(below)
