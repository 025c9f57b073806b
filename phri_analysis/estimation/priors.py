"""The object prior: what a shape says about the 10 inertial parameters (issue 25).

* **Mesh integrals** (:func:`mesh_moments`): volume, first and second moments of a
  closed triangle mesh by signed tetrahedra from the origin, exact for polyhedra;
  a homogeneous part of density ρ has the pseudo-inertia ``ρ [[Σ, s], [sᵀ, V]]``.
* **Support** (:func:`bounding_ellipsoid`, Wensing, Kim & Slotine 2017): all the mass
  lies in the ellipsoid ``(x - c)ᵀ A (x - c) <= 1`` iff ``tr(P Q) >= 0`` with
  ``Q = [[-A, A c], [cᵀA, 1 - cᵀA c]]`` and ``P ≽ 0`` — an LMI on θ.
* **Density**: part-wise homogeneous density on the mesh, ``θ = B m`` with ``B`` the
  unit-mass parameters of each part; the part masses (or, with the densities' ratio
  given, one scale) are fitted to the data (HPS, Nadeau et al. 2023).
* **Prior toward the guess** (Lee & Park 2019; Lee, Wensing & Park 2020): the entropic
  (log-det Bregman) divergence of the pseudo-inertias
  ``D(P ‖ P0) = -log det(P0⁻¹ P) + tr(P0⁻¹ P) - 4``, weighted by ``1/r_J²``, plus the
  metric's mass/first-moment block held tighter, by ``1/r_k² - 1/r_J²`` for the mass and
  for the first moment along each of the model's principal axes, added to the data's
  ``½ θᵀFθ - gᵀθ``; ``r_J >= r_k`` (all <= ``rel_sd``) are chosen by the evidence
  (type-II maximum likelihood of the Gaussian approximation; per axis a departure is
  kept only when the boundary likelihood-ratio test finds it at 5 %), so the weights
  follow what the data determine and how well they bear the model out.  The data's
  information ``F`` sets how much of each direction the data decides: where ``F`` is
  large the data wins, where it is small (the inertia of a 20 g tool) the guess does.
  Solved with cvxpy (Clarabel).

:func:`fit_with_prior` returns the estimate, its covariance from the Hessian of the
whole objective (data + prior), the share of each parameter's precision that comes from
the data (the diagonal of the resolution matrix ``Cov·F``, "data" from 0.5) and the
conflicts: a prior the data contradicts (a shape too large, a wrong density split, a
wrong mass) fails a χ² test at ``conflict_p``, and is reported, never silently trusted.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from phri_analysis.dynamics import (
    PARAMETER_NAMES,
    pseudo_inertia,
    regressor,
    theta_from_pseudo_inertia,
)
from phri_analysis.errors import ConfigError, EstimationError

__all__ = [
    "DataTerm",
    "Ellipsoid",
    "MeshMoments",
    "ObjectPrior",
    "PartShape",
    "PriorFit",
    "accel_noise_information",
    "bounding_ellipsoid",
    "box_mesh",
    "corrected_for_accel_noise",
    "data_term",
    "data_term_from_estimate",
    "data_term_from_first_moments",
    "fit_with_prior",
    "homogeneous_fit",
    "mesh_moments",
    "part_basis",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The basis ``E_i = ∂P/∂θ_i`` of the pseudo-inertia (P is linear in θ).
_E = np.stack([pseudo_inertia(np.eye(10)[i]) for i in range(10)])


# --------------------------------------------------------------------------- meshes


@dataclass(frozen=True)
class MeshMoments:
    """Moments of a unit-density solid, in the frame of the mesh's vertices.

    Parameters
    ----------
    volume_m3 : float
        V (m³), > 0 for a closed outward-oriented mesh.
    first_m4 : ndarray, shape (3,)
        ``∫ x dV`` (m⁴).
    second_m5 : ndarray, shape (3, 3)
        ``∫ x xᵀ dV`` (m⁵), symmetric.
    """

    volume_m3: float
    first_m4: Array = field(repr=False)
    second_m5: Array = field(repr=False)

    def theta(self, density_kg_m3: float) -> Array:
        """The solid's inertial parameters at a homogeneous density.

        Parameters
        ----------
        density_kg_m3 : float
            ρ (kg/m³).

        Returns
        -------
        ndarray, shape (10,)
            θ (kg, kg m, kg m²) about the mesh frame's origin, in its axes.
        """
        P = np.zeros((4, 4))
        P[:3, :3] = self.second_m5
        P[:3, 3] = P[3, :3] = self.first_m4
        P[3, 3] = self.volume_m3
        return theta_from_pseudo_inertia(density_kg_m3 * P)


def mesh_moments(vertices: ArrayLike, faces: ArrayLike) -> MeshMoments:
    """Volume and moments of a closed, outward-oriented triangle mesh (exact).

    Each face and the origin span a tetrahedron of signed volume ``D/6``,
    ``D = a·(b×c)``; its moments are ``D/24 (a+b+c)`` and
    ``D/120 (aaᵀ + bbᵀ + ccᵀ + (a+b+c)(a+b+c)ᵀ)``; the signs cancel outside the solid.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
        Vertex positions (m), in the frame the moments are wanted in (r for a prior).
    faces : array_like, shape (F, 3)
        Vertex indices of each triangle, counter-clockwise seen from outside.

    Returns
    -------
    MeshMoments
        Exact for the polyhedron; an open or inward mesh gives a wrong (even negative)
        volume, which :func:`part_basis` refuses.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    D = np.einsum("ij,ij->i", a, np.cross(b, c))
    s = a + b + c
    vol = float(D.sum() / 6.0)
    first = (D[:, None] * s).sum(axis=0) / 24.0
    outer = (
        np.einsum("i,ij,ik->jk", D, a, a)
        + np.einsum("i,ij,ik->jk", D, b, b)
        + np.einsum("i,ij,ik->jk", D, c, c)
        + np.einsum("i,ij,ik->jk", D, s, s)
    )
    return MeshMoments(vol, first, outer / 120.0)


def box_mesh(lo: ArrayLike, hi: ArrayLike) -> tuple[Array, IntArray]:
    """The closed mesh of the axis-aligned box ``lo <= x <= hi``.

    Parameters
    ----------
    lo, hi : array_like, shape (3,)
        Opposite corners (m), ``lo < hi`` on every axis.

    Returns
    -------
    vertices : ndarray, shape (8, 3)
        The corners (m), same frame as ``lo`` / ``hi``.
    faces : ndarray, shape (12, 3)
        Outward-oriented triangles (vertex indices).
    """
    lo_, hi_ = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    v = lo_ + corners * (hi_ - lo_)
    f = np.array(
        [
            [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
            [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],
        ],
        dtype=np.int64,
    )  # fmt: skip
    return v, f


@dataclass(frozen=True)
class Ellipsoid:
    """The ellipsoid ``{x : (x - centre)ᵀ A (x - centre) <= 1}``.

    Parameters
    ----------
    A : ndarray, shape (3, 3)
        Symmetric positive definite shape matrix (m⁻²).
    centre : ndarray, shape (3,)
        Its centre (m), in the frame of the points it bounds (r for a prior).
    """

    A: Array = field(repr=False)
    centre: Array = field(repr=False)

    @property
    def Q(self) -> Array:
        """The 4×4 ``Q`` of Wensing, Kim & Slotine (2017): ``tr(P Q) >= 0`` inside."""
        Ac = self.A @ self.centre
        Q = np.zeros((4, 4))
        Q[:3, :3] = -self.A
        Q[:3, 3] = Q[3, :3] = Ac
        Q[3, 3] = 1.0 - self.centre @ Ac
        return Q

    @property
    def radius_m(self) -> float:
        """The largest semi-axis (m)."""
        return float(1.0 / np.sqrt(np.linalg.eigvalsh(self.A)[0]))


def bounding_ellipsoid(points: ArrayLike, *, tol: float = 1e-7) -> Ellipsoid:
    """The minimum-volume ellipsoid that holds ``points`` (Khachiyan's algorithm).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        The points (m), N >= 4 not on one plane (e.g. a mesh's vertices in r).
    tol : float
        Stopping tolerance on the step of Khachiyan's weights.

    Returns
    -------
    Ellipsoid
        Grown, after the iteration, so that every point lies inside (or on) it.

    Raises
    ------
    EstimationError
        The points span no volume.
    """
    X = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if X.shape[0] < 4 or np.linalg.matrix_rank(X - X.mean(axis=0)) < 3:
        msg = "bounding ellipsoid: the points span no volume (need 4 or more off one plane)"
        raise EstimationError(msg)
    n, d = X.shape
    Qm = np.hstack([X, np.ones((n, 1))]).T
    u = np.full(n, 1.0 / n)
    for _ in range(10000):
        Xm = Qm @ (u[:, None] * Qm.T)
        M = np.einsum("ij,ji->i", Qm.T, np.linalg.solve(Xm, Qm))
        j = int(np.argmax(M))
        step = (M[j] - d - 1.0) / ((d + 1.0) * (M[j] - 1.0))
        new = (1.0 - step) * u
        new[j] += step
        done = np.linalg.norm(new - u) < tol
        u = new
        if done:
            break
    c = X.T @ u
    S = X.T @ (u[:, None] * X) - np.outer(c, c)
    A = np.linalg.inv(S) / d
    # Khachiyan stops within tol: grow to hold every point exactly
    r = np.einsum("ij,jk,ik->i", X - c, A, X - c).max()
    return Ellipsoid(A / max(r, 1.0), c)


# --------------------------------------------------------------------------- the prior


@dataclass(frozen=True, eq=False)
class PartShape:
    """One homogeneous part of the object's shape.

    Parameters
    ----------
    name : str
        Its name (a file's stem, ``handle``, ...), in messages.
    vertices : ndarray, shape (V, 3)
        Vertex positions in r (m).
    faces : ndarray, shape (F, 3)
        Outward-oriented triangles (vertex indices): a closed mesh.
    """

    name: str
    vertices: Array = field(repr=False)
    faces: IntArray = field(repr=False)


@dataclass(frozen=True, eq=False)
class ObjectPrior:
    """What is known of the object's shape, in r.

    Parameters
    ----------
    parts : tuple of PartShape
        The shape as homogeneous parts (one part: homogeneous density); empty with
        ``bbox`` only.
    bbox_m : (2, 3) or None
        ``[lo, hi]`` of a box in r that holds the object (support only when no parts).
    densities : tuple of float or None
        The parts' densities, relative (the split is given: one scale is fitted);
        None: each part's mass is fitted (>= 0).
    mass_kg, mass_std_kg : float or None
        A weighed mass and its standard deviation (default 2 % of it).
    rel_sd : float
        How far (relative, in the entropic metric) the object may be from the density
        model: the prior's weight is ``1/rel_sd²`` (default 0.1: a tool's screws,
        ferrules and hollows).
    conflict_p : float
        A prior whose test against the data has a p-value below this is a conflict.
    source : str
        Where it came from (a file, ``--bbox``), named in messages.
    """

    parts: tuple[PartShape, ...] = ()
    bbox_m: Array | None = field(default=None, repr=False)
    densities: tuple[float, ...] | None = None
    mass_kg: float | None = None
    mass_std_kg: float | None = None
    rel_sd: float = 0.1
    conflict_p: float = 1e-3
    source: str = ""

    def __post_init__(self) -> None:
        where = self.source or "object prior"
        if not self.parts and self.bbox_m is None:
            msg = f"{where}: a prior needs a shape (mesh parts) or a bounding box"
            raise ConfigError(msg)
        if self.bbox_m is not None:
            b = np.asarray(self.bbox_m, dtype=np.float64)
            if b.shape != (2, 3) or not np.all(np.isfinite(b)) or np.any(b[1] <= b[0]):
                msg = (
                    f"{where}: bbox must be [lo, hi] with lo < hi on every axis, got {b.tolist()}"
                )
                raise ConfigError(msg)
            object.__setattr__(self, "bbox_m", b)
        if self.densities is not None:
            d = tuple(float(x) for x in self.densities)
            if len(d) != len(self.parts) or not all(x > 0 for x in d):
                msg = (
                    f"{where}: densities: one positive number per part ({len(self.parts)}), "
                    f"got {list(d)}"
                )
                raise ConfigError(msg)
            object.__setattr__(self, "densities", d)
        if self.mass_kg is not None and not self.mass_kg > 0:
            msg = f"{where}: mass_kg must be > 0, got {self.mass_kg}"
            raise ConfigError(msg)
        if not (self.rel_sd > 0 and 0 < self.conflict_p < 1):
            msg = (
                f"{where}: rel_sd > 0 and 0 < conflict_p < 1, got {self.rel_sd}, {self.conflict_p}"
            )
            raise ConfigError(msg)

    def points(self) -> Array:
        """Every vertex of the shape (or the box's corners), (N, 3), m in r."""
        if self.parts:
            return np.vstack([p.vertices for p in self.parts])
        assert self.bbox_m is not None
        return box_mesh(self.bbox_m[0], self.bbox_m[1])[0]

    def support(self) -> Ellipsoid:
        """The support ellipsoid: the box's (semi-axes √3 × half-sides) or the shape's."""
        if not self.parts:
            assert self.bbox_m is not None
            half = 0.5 * (self.bbox_m[1] - self.bbox_m[0])
            return Ellipsoid(np.diag(1.0 / (3.0 * half**2)), self.bbox_m.mean(axis=0))
        return bounding_ellipsoid(self.points())


def part_basis(prior: ObjectPrior) -> Array:
    """The unit-mass inertial parameters of each part: the density model's basis.

    A part of mass 1 kg spread homogeneously over its mesh; with ``densities`` the parts
    are summed at their relative densities and scaled to 1 kg.

    Parameters
    ----------
    prior : ObjectPrior
        Its parts (or, with none, its box as one homogeneous part).

    Returns
    -------
    ndarray, shape (10, K)
        Column k is θ (kg = 1, kg m, kg m², about r's origin, r axes) of part k; K is
        the number of parts, 1 when ``densities`` fix the split.

    Raises
    ------
    ConfigError
        A part that encloses no volume (open or inward mesh).
    """
    parts = prior.parts
    if not parts:
        assert prior.bbox_m is not None
        v, f = box_mesh(prior.bbox_m[0], prior.bbox_m[1])
        parts = (PartShape("bbox", v, f),)
    cols = []
    for p in parts:
        mm = mesh_moments(p.vertices, p.faces)
        if not mm.volume_m3 > 0:
            msg = f"{prior.source}: part {p.name!r} encloses no volume ({mm.volume_m3:.3g} m³)"
            raise ConfigError(msg)
        cols.append(mm.theta(1.0 / mm.volume_m3))
    B = np.stack(cols, axis=1)
    if prior.densities is not None:
        vol = np.array([mesh_moments(p.vertices, p.faces).volume_m3 for p in parts])
        w = np.asarray(prior.densities) * vol
        B = (B @ (w / w.sum()))[:, None]
    return np.asarray(B)


# --------------------------------------------------------------------------- data


@dataclass(frozen=True, eq=False)
class DataTerm:
    """The data's quadratic ``½ θᵀ F θ - gᵀ θ`` (the negative log-likelihood, θ in r).

    Parameters
    ----------
    information : ndarray, shape (10, 10)
        ``F = Σ Φᵀ W Φ`` with W the inverse noise covariance (units of 1/θᵢθⱼ).
    g : ndarray, shape (10,)
        ``Σ Φᵀ W y``.
    rank : int
        The number of directions the data identify (0..10).
    """

    information: Array = field(repr=False)
    g: Array = field(repr=False)
    rank: int


def _rank(F: Array, rtol: float) -> int:
    s = np.sqrt(np.diag(F))
    s = np.where(s > 0, s, 1.0)
    ev = np.linalg.eigvalsh(F / np.outer(s, s))
    return int(np.sum(ev > rtol * max(ev[-1], 1e-300)))


def data_term(
    Phi: ArrayLike,
    y: ArrayLike,
    *,
    sigma: ArrayLike | None = None,
    accel_sigma: tuple[float, float] | None = None,
    rtol: float = 1e-8,
) -> DataTerm:
    """The data term of a regressor stack.

    Parameters
    ----------
    Phi : array_like, shape (N, 6, 10)
        The regressor (18) of each sample, in r.
    y : array_like, shape (N, 6)
        The wrench on the object about r's origin, in r (N, N m).
    sigma : array_like, shape (6,), optional
        Noise standard deviation per channel (N, N m), white; None: from the residuals
        of the least-squares fit.
    accel_sigma : (float, float), optional
        White noise on the accelerations Φ was built from: linear (m/s²) and angular
        (rad/s²) σ per axis.  Φ is linear in them, so ``ΦᵀWΦ`` overstates the
        information by ``N E[ΔΦᵀWΔΦ]``, which is subtracted (the bias-corrected least
        squares of errors in variables; kept positive semidefinite).  None: Φ exact.
    rtol : float
        Relative eigenvalue threshold of the rank (on the scaled information).

    Returns
    -------
    DataTerm
    """
    P = np.asarray(Phi, dtype=np.float64)
    Y = np.asarray(y, dtype=np.float64)
    if P.ndim != 3 or P.shape[1:] != (6, 10) or Y.shape != P.shape[:2]:
        msg = f"data_term: expected Phi (N, 6, 10) and y (N, 6), got {P.shape} and {Y.shape}"
        raise EstimationError(msg)
    if sigma is None:
        A = P.reshape(-1, 10)
        th = np.linalg.lstsq(A, Y.ravel(), rcond=None)[0]
        e = Y - P @ th
        dof = max(P.shape[0] - 10 / 6, 1.0)
        s = np.sqrt(np.sum(e**2, axis=0) / dof)
    else:
        s = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (6,))
    w = 1.0 / np.maximum(s, 1e-300) ** 2
    F = np.einsum("nij,i,nik->jk", P, w, P)
    g = np.einsum("nij,i,ni->j", P, w, Y)
    if accel_sigma is not None and any(x > 0 for x in accel_sigma):
        F = _psd_minus(F, accel_noise_information(P.shape[0], w, accel_sigma))
    return DataTerm(F, g, _rank(F, rtol))


def accel_noise_information(
    n_samples: int, weights: ArrayLike, accel_sigma: tuple[float, float]
) -> Array:
    """``N E[ΔΦᵀWΔΦ]``: what white noise on the accelerations adds to ``ΦᵀWΦ``.

    Parameters
    ----------
    n_samples : int
        N, the samples summed.
    weights : array_like, shape (6,)
        W's diagonal (1/σ² per wrench channel).
    accel_sigma : (float, float)
        σ per axis of the linear (m/s²) and angular (rad/s²) acceleration's noise.

    Returns
    -------
    ndarray, shape (10, 10)
    """
    w = np.broadcast_to(np.asarray(weights, dtype=np.float64), (6,))
    z, eye = np.zeros((3, 3)), np.eye(3)
    Da = regressor(eye, z, z, z)  # ∂Φ/∂a_i (3, 6, 10), g = ω = ω̇ = 0
    Dw = regressor(z, z, z, eye)  # ∂Φ/∂ω̇_i
    sa, sw = accel_sigma
    C = sa**2 * np.einsum("kij,i,kil->jl", Da, w, Da)
    C += sw**2 * np.einsum("kij,i,kil->jl", Dw, w, Dw)
    return np.asarray(n_samples * C)


def _psd_minus(F: Array, C: Array) -> Array:
    """``F - C`` with its negative eigenvalues (scaled by F's diagonal) set to 0."""
    s_ = np.sqrt(np.abs(np.diag(F)))
    s_ = np.where(s_ > 0, s_, 1.0)
    ev, V = np.linalg.eigh((F - C) / np.outer(s_, s_))
    out = (V * np.clip(ev, 0.0, None)) @ V.T * np.outer(s_, s_)
    return np.asarray(0.5 * (out + out.T))


def corrected_for_accel_noise(
    theta: ArrayLike,
    cov: ArrayLike,
    information: ArrayLike,
    noise_information: ArrayLike,
    *,
    rtol: float = 1e-8,
) -> tuple[Array, Array]:
    """A least-squares fit corrected for the noise on the accelerations (errors in
    variables): ``θ_c = T θ``, ``Cov_c = T Cov Tᵀ`` with ``T = (M - ΔM)⁺ M``.

    The fit solved ``M θ = ΦᵀWy`` with ``M = ΦᵀWΦ``, which noise on Φ inflates by
    ``ΔM`` (:func:`accel_noise_information`): the bias-corrected solve is
    ``(M - ΔM) θ_c = M θ`` (``M - ΔM`` kept positive semidefinite, as in
    :func:`data_term`), and the fit's own covariance (e.g. with its correlated-residual
    correction) is carried through the same linear map.

    Parameters
    ----------
    theta : array_like, shape (10,) (or longer: the first 10 are taken)
    cov : array_like, shape (10, 10) (or larger)
    information : array_like, shape (10, 10)
        M, with the weights the fit used (up to a common scale, as ΔM's).
    noise_information : array_like, shape (10, 10)
        ΔM, with the same weights.
    rtol : float
        Relative threshold of the pseudo-inverse (on the scaled matrix).

    Returns
    -------
    theta_c : ndarray, shape (10,)
    cov_c : ndarray, shape (10, 10)
    """
    th = np.asarray(theta, dtype=np.float64)[:10]
    C = np.asarray(cov, dtype=np.float64)[:10, :10]
    M = np.asarray(information, dtype=np.float64)
    Mc = _psd_minus(M, np.asarray(noise_information, dtype=np.float64))
    s = np.sqrt(np.abs(np.diag(M)))
    s = np.where(s > 0, s, 1.0)
    S = np.outer(s, s)
    Ts = np.linalg.pinv(Mc / S, rcond=rtol, hermitian=True) @ (M / S)
    T = Ts * s[None, :] / s[:, None]  # T = D⁻¹ T_s D, D = diag(s)
    cov_c = T @ C @ T.T
    return T @ th, 0.5 * (cov_c + cov_c.T)


def data_term_from_estimate(theta: ArrayLike, cov: ArrayLike, *, rtol: float = 1e-8) -> DataTerm:
    """The data term of a fit: ``F = Cov⁺`` (its identifiable subspace), ``g = F θ``.

    Parameters
    ----------
    theta : array_like, shape (10,) (or longer: the first 10 are taken)
        The fit's θ in r (kg, kg m, kg m²).
    cov : array_like, shape (10, 10) (or larger)
        Its covariance (e.g. :class:`~phri_analysis.estimation.estimate.Estimate`'s,
        which includes the correlated-residual correction).
    rtol : float
        Relative threshold of the pseudo-inverse and of the rank.

    Returns
    -------
    DataTerm
        ``F = Cov⁺`` on the identifiable subspace, ``g = F θ``.
    """
    th = np.asarray(theta, dtype=np.float64)[:10]
    C = np.asarray(cov, dtype=np.float64)[:10, :10]
    s = np.sqrt(np.abs(np.diag(C)))
    s = np.where(s > 0, s, 1.0)
    F = np.linalg.pinv(C / np.outer(s, s), rcond=rtol, hermitian=True) / np.outer(s, s)
    F = 0.5 * (F + F.T)
    return DataTerm(F, F @ th, _rank(F, rtol))


def data_term_from_first_moments(
    theta4: ArrayLike, information: ArrayLike, *, rtol: float = 1e-8
) -> DataTerm:
    """The data term of a static set: it determines the mass and first moments only.

    Parameters
    ----------
    theta4 : array_like, shape (4,)
        ``[m, m c_x, m c_y, m c_z]`` in r (kg, kg m), e.g.
        :meth:`~phri_analysis.estimation.static.StaticFit.first_moments_r`.
    information : array_like, shape (4, 4)
        Its information (inverse covariance; kg⁻², kg⁻² m⁻¹, kg⁻² m⁻²).
    rtol : float
        Relative eigenvalue threshold of the rank.

    Returns
    -------
    DataTerm
        ``F`` (10, 10) with the information in its mass/first-moment block and zeros for
        the six inertia entries (nothing accelerates: the data say nothing of them),
        ``g = F θ``; rank <= 4.
    """
    th = np.zeros(10)
    th[:4] = np.asarray(theta4, dtype=np.float64)
    F = np.zeros((10, 10))
    F[:4, :4] = np.asarray(information, dtype=np.float64)
    F = 0.5 * (F + F.T)
    s = np.sqrt(np.abs(np.diag(F)[:4]))
    s = np.where(s > 0, s, 1.0)
    ev = np.linalg.eigvalsh(F[:4, :4] / np.outer(s, s))
    rank = int(np.sum(ev > rtol * max(float(ev[-1]), 1e-300)))
    return DataTerm(F, F @ th, rank)


# --------------------------------------------------------------------------- fits


def homogeneous_fit(term: DataTerm, B: Array) -> Array:
    """Part masses ``m >= 0`` (K,) minimising ``½ (Bm)ᵀ F (Bm) - gᵀ B m`` (HPS).

    Parameters
    ----------
    term : DataTerm
        The data.
    B : ndarray, shape (10, K)
        Unit-mass part parameters (:func:`part_basis`), about r's origin.

    Returns
    -------
    ndarray, shape (K,)
        The part masses (kg), each >= 0 (non-negative least squares).
    """
    from scipy.optimize import nnls

    H = B.T @ term.information @ B
    r = B.T @ term.g
    ev, V = np.linalg.eigh(0.5 * (H + H.T))
    keep = ev > 1e-12 * max(ev[-1], 1e-300)
    L = (V[:, keep] * np.sqrt(ev[keep])).T  # H = LᵀL on its range
    z = (V[:, keep].T @ r) / np.sqrt(ev[keep])
    m, _ = nnls(L, z)
    return np.asarray(m)


@dataclass(frozen=True, eq=False)
class PriorFit:
    """A prior-aware estimate.

    Parameters
    ----------
    theta : ndarray, shape (10,)
        The estimate: θ in r about its origin (kg, kg m, kg m²).
    cov : ndarray, shape (10, 10)
        Its covariance, data and prior (the Hessian of the whole objective, inverted).
    theta_std : ndarray, shape (10,)
        Standard errors (θ's units).
    data_share : ndarray, shape (10,)
        The share of each parameter's precision that comes from the data (0..1).
    determined_by : tuple of str, length 10
        Per parameter, ``data`` (share >= 0.5) or ``prior``.
    prior_theta : ndarray, shape (10,)
        The density model's θ, ``B m`` (kg, kg m, kg m²).
    part_masses_kg : ndarray, shape (K,)
        Its part masses (kg).
    conflicts : tuple of str
        What the data contradict in the prior (empty: none).
    statistic, dof, p_value : float, int, float
        The χ² test of the shape and density against the data.
    support_active : bool
        The support constraint holds with equality (the fit is on it).
    solver : str
        The convex solver's name and status.
    rel_sd : float
        The departure from the density model the data chose (evidence) for the
        pseudo-inertia, at most the prior's ``rel_sd`` (the mass and first moments may
        be held tighter).
    notes : tuple of str
        What the user must know of where the numbers come from (e.g. a static set:
        the inertia from the prior alone).
    """

    theta: Array = field(repr=False)
    cov: Array = field(repr=False)
    theta_std: Array = field(repr=False)
    data_share: Array = field(repr=False)
    determined_by: tuple[str, ...]
    prior_theta: Array = field(repr=False)
    part_masses_kg: Array = field(repr=False)
    conflicts: tuple[str, ...]
    statistic: float
    dof: int
    p_value: float
    support_active: bool
    solver: str
    rel_sd: float = float("nan")
    notes: tuple[str, ...] = ()

    @property
    def conflict(self) -> bool:
        """Whether the data contradicts the prior."""
        return bool(self.conflicts)

    def verdict(self) -> str:
        """``determined by data: ...; by prior: ...`` (and the conflicts)."""
        d = [n for n, w in zip(PARAMETER_NAMES, self.determined_by, strict=True) if w == "data"]
        p = [n for n, w in zip(PARAMETER_NAMES, self.determined_by, strict=True) if w == "prior"]
        text = f"determined by data: {', '.join(d) or 'none'}; by prior: {', '.join(p) or 'none'}"
        if self.conflicts:
            text += "; CONFLICT: " + "; ".join(self.conflicts)
        if self.notes:
            text += "; " + "; ".join(self.notes)
        return text

    def to_dict(self) -> dict[str, object]:
        """JSON-ready mapping."""
        return {
            "theta": self.theta.tolist(),
            "theta_std": self.theta_std.tolist(),
            "data_share": self.data_share.tolist(),
            "determined_by": dict(zip(PARAMETER_NAMES, self.determined_by, strict=True)),
            "prior_theta": self.prior_theta.tolist(),
            "part_masses_kg": self.part_masses_kg.tolist(),
            "conflicts": list(self.conflicts),
            "statistic": self.statistic,
            "dof": self.dof,
            "p_value": self.p_value,
            "support_active": self.support_active,
            "solver": self.solver,
            "rel_sd": self.rel_sd,
            "notes": list(self.notes),
        }


def _metric(P: Array) -> Array:
    """``H_ij = tr(P⁻¹ E_i P⁻¹ E_j)``: the Hessian of ``-log det P(θ)`` (the affine-invariant
    metric of Lee & Park at P)."""
    Pi = np.linalg.inv(P)
    M = np.einsum("ab,ibc->iac", Pi, _E)
    return np.asarray(np.einsum("iab,jba->ij", M, M))


def _scales(m0: float, L: float) -> Array:
    return np.array([m0] + [m0 * L] * 3 + [m0 * L * L] * 6)


#: Clarabel's gap tolerances, tighter than its defaults (1e-8): the objective is scaled
#: by the data's largest curvature, and a static set's well-determined mass (1e9 against
#: the prior's 1e2 on the inertia) left the inertia at the default tolerance's mercy
#: (1.2 % off the prior's).
_TOL = {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12}


def _solve(
    F: Array,
    g: Array,
    P0: Array | None,
    weight: float,
    Q: Array,
    extra: Array | None = None,
    Bs: Array | None = None,
) -> tuple[Array, str]:
    """``min ½ uᵀFu - gᵀu + w (-log det P(u) + tr(P0⁻¹ P(u)))`` s.t. ``P(u) ≽ 0``,
    ``tr(P(u) Q) >= 0`` (scaled variables), by Clarabel through cvxpy."""
    from importlib import import_module

    cp: Any = import_module("cvxpy")  # cvxpy ships no type information

    ev, V = np.linalg.eigh(0.5 * (F + F.T))
    ev = np.clip(ev, 0.0, None)
    Lt = (V * np.sqrt(ev)).T
    c = max(float(ev.max()), 1e-12)  # objective scale: the solver's tolerances are absolute
    u = cp.Variable(10)
    X = cp.Variable((4, 4), symmetric=True)
    M = _E.reshape(10, 16).T
    cons = [cp.vec(X, order="C") == M @ u, cp.trace(X @ Q) >= 0]
    obj = 0.5 * cp.sum_squares(Lt @ u) / c - (g / c) @ u
    if P0 is not None and weight > 0:
        obj = obj + (weight / c) * (-cp.log_det(X) + cp.trace(np.linalg.inv(P0) @ X))
    else:
        cons.append(X >> 0)
    if extra is not None and Bs is not None and np.any(extra):
        # the mass and first moments held tighter to the density model B m, its part
        # masses m >= 0 fitted jointly (the metric's block, quadratic)
        ev_e, V_e = np.linalg.eigh(0.5 * (extra + extra.T))
        Le = (V_e * np.sqrt(np.clip(ev_e, 0.0, None))).T
        m = cp.Variable(Bs.shape[1], nonneg=True)
        obj = obj + 0.5 * cp.sum_squares(Le @ (u - Bs @ m)) / c
    prob = cp.Problem(cp.Minimize(obj), cons)
    try:
        with warnings.catch_warnings():  # an inaccurate tight solve is redone below
            warnings.simplefilter("ignore")
            prob.solve(solver=cp.CLARABEL, **_TOL)
        if prob.status != "optimal":  # tight tolerances not reached: Clarabel's own
            prob.solve(solver=cp.CLARABEL)
    except cp.SolverError:
        prob.solve(solver=cp.SCS, eps=1e-9, max_iters=200000)
    status = f"{prob.solver_stats.solver_name if prob.solver_stats else '?'}: {prob.status}"
    if u.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        msg = f"the prior-aware fit failed ({status})"
        raise EstimationError(msg)
    return np.asarray(u.value, dtype=np.float64), status


def fit_with_prior(term: DataTerm, prior: ObjectPrior) -> PriorFit:
    """The prior-aware estimate: data + support + density + entropic divergence.

    Parameters
    ----------
    term : DataTerm
        The data (:func:`data_term` of the regressor stack,
        :func:`data_term_from_estimate` of a fit, or
        :func:`data_term_from_first_moments` of a static set), θ in r.
    prior : ObjectPrior
        The shape (parts or box), densities, weighed mass and weights.

    Returns
    -------
    PriorFit
        The estimate in r, its covariance and verdict, the conflicts found.

    Raises
    ------
    EstimationError
        The convex solver failed.
    """
    from scipy.stats import chi2, norm

    F_d, g_d = term.information, term.g
    F, g = F_d.copy(), g_d.copy()
    if prior.mass_kg is not None:  # the weighed mass as one more observation
        sm = prior.mass_std_kg if prior.mass_std_kg is not None else 0.02 * prior.mass_kg
        F[0, 0] += 1.0 / sm**2
        g[0] += prior.mass_kg / sm**2
    B = part_basis(prior)
    masses = homogeneous_fit(DataTerm(F, g, term.rank), B)
    theta_p = B @ masses
    ell = prior.support()
    m0 = float(theta_p[0]) if theta_p[0] > 0 else (prior.mass_kg or 1e-3)
    L = ell.radius_m
    D = _scales(m0, L)
    S = np.diag([L, L, L, 1.0])
    Fs, gs = D[:, None] * F * D[None, :], D * g
    Fds = D[:, None] * F_d * D[None, :]
    Qs = S @ ell.Q @ S
    weight = 1.0 / prior.rel_sd**2 if prior.parts else 1.0
    u_p = theta_p / D
    P0 = pseudo_inertia(u_p) if theta_p[0] > 0 else None
    if P0 is not None and np.linalg.eigvalsh(P0)[0] <= 1e-12 * np.trace(P0):
        P0 = None  # a part with zero mass in a flat direction: no divergence to it
    rel_used = prior.rel_sd if prior.parts else 1.0
    extra = None
    if P0 is not None and prior.parts:
        H0 = _metric(P0)
        T = _first_moment_axes(u_p)
        rel_used, rel_h = _evidence_rel_sd(Fs, gs, u_p, H0, prior.rel_sd, T)
        weight = 1.0 / rel_used**2
        extra = _prior_precision(H0, rel_used, rel_h, T) - H0 / rel_used**2
    u, status = _solve(Fs, gs, P0, weight, Qs, extra, B / D[:, None])
    P_hat = pseudo_inertia(u)
    active = bool(np.trace(P_hat @ Qs) <= 1e-6 * max(float(u[0]), 1e-300))
    Pi_hat = np.zeros((10, 10))
    if P0 is not None:
        Pi_hat += weight * _metric(P_hat)
    if extra is not None:
        Pi_hat += extra
    if P0 is not None and prior.parts:
        # the part masses are fitted, not known: no prior precision along θ = B m (the
        # mass-scale directions), Π_eff = Π - ΠB (BᵀΠB)⁻¹ BᵀΠ
        Bs = B / D[:, None]
        PB = Pi_hat @ Bs
        Pi_hat = Pi_hat - PB @ np.linalg.pinv(Bs.T @ PB, hermitian=True) @ PB.T
    H = Fs + Pi_hat
    cov_u = np.linalg.pinv(0.5 * (H + H.T), hermitian=True)
    share = np.clip(np.diag(cov_u @ Fs), 0.0, 1.0)
    by = tuple("data" if s >= 0.5 else "prior" for s in share)
    theta = u * D
    cov = D[:, None] * cov_u * D[None, :]
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))

    conflicts: list[str] = []
    # the shape and density against the data: T = dᵀ(F⁺ - (F + Π)⁻¹)d, d = g - Fθ_p, Π the
    # prior's precision; χ² with rank(F) minus the fitted part masses as degrees of freedom
    stat, dof, pval = 0.0, 0, 1.0
    if P0 is not None and prior.parts:
        # the test allows the whole stated departure rel_sd, not the one the data chose
        Pi = _metric(P0) / prior.rel_sd**2
        d = gs - Fds @ u_p
        Fp = np.linalg.pinv(Fds, rcond=1e-10, hermitian=True)
        stat = float(d @ Fp @ d - d @ np.linalg.solve(Fds + Pi, d))
        dof = max(term.rank - B.shape[1], 1)
        pval = float(chi2.sf(stat, dof))
        if pval < prior.conflict_p:
            z = _worst(Fds, Pi, d)
            conflicts.append(
                f"the shape/density prior does not fit the data (χ² = {stat:.3g} on {dof} dof, "
                f"p = {pval:.2g}; most in {z})"
            )
    if prior.mass_kg is not None:
        sm = prior.mass_std_kg if prior.mass_std_kg is not None else 0.02 * prior.mass_kg
        Cd = np.linalg.pinv(F_d, rcond=1e-10, hermitian=True)
        m_d, v_d = float((Cd @ g_d)[0]), float(Cd[0, 0])
        if v_d > 0:
            zm = (m_d - prior.mass_kg) / np.sqrt(v_d + sm**2)
            if abs(zm) > norm.isf(prior.conflict_p / 2):
                conflicts.append(
                    f"the given mass {prior.mass_kg:.4g} kg is not the data's "
                    f"{m_d:.4g} ± {np.sqrt(v_d):.2g} kg (z = {zm:.3g})"
                )
    if not prior.parts:  # a box: the data's CoM must lie in it
        Cd = np.linalg.pinv(Fds, rcond=1e-10, hermitian=True)
        ud = Cd @ (D * g_d)
        if ud[0] > 0:
            c = ud[1:4] / ud[0] * L
            lo, hi = prior.bbox_m[0], prior.bbox_m[1]  # type: ignore[index]
            out = np.maximum(lo - c, 0) + np.maximum(c - hi, 0)
            sd = np.sqrt(np.clip(np.diag(Cd)[1:4], 0, None)) / ud[0] * L
            if np.any(out > norm.isf(prior.conflict_p / 2) * sd):
                conflicts.append(
                    f"the data's centre of mass {np.round(c, 4).tolist()} m lies outside the "
                    f"box {prior.bbox_m.tolist()}"  # type: ignore[union-attr]
                )
    return PriorFit(
        theta,
        cov,
        std,
        share,
        by,
        theta_p,
        masses,
        tuple(conflicts),
        stat,
        dof,
        pval,
        active,
        status,
        rel_used,
    )


def _first_moment_axes(u_p: Array) -> Array:
    """``T`` (4, 4): the mass and the first moment's departure along each principal axis
    ``e_k`` of the density model (about its CoM ``c``): row k of ``T`` applied to
    ``δ(m, h)`` is ``δm`` (k = 0) or ``e_k·δh - (e_k·c) δm`` (≈ ``m e_k·δc``)."""
    P = pseudo_inertia(u_p)
    m = float(P[3, 3])
    c = P[:3, 3] / m
    _, E = np.linalg.eigh(P[:3, :3] - m * np.outer(c, c))
    T = np.zeros((4, 4))
    T[0, 0] = 1.0
    T[1:, 1:] = E.T
    T[1:, 0] = -E.T @ c
    return T


def _prior_precision(H0: Array, r_inertia: float, r_first: Array, T: Array) -> Array:
    """``Π = H0 / r_J²`` plus, where the mass and the first moment along a principal axis
    are held tighter (``r_k < r_J``, k over the rows of ``T``: mass, the three axes), H0's
    mass/first-moment block scaled by ``√(1/r_k² - 1/r_J²)`` on both sides in the
    coordinates ``T`` (all ``r_k`` equal: that many times the block)."""
    Pi = H0 / r_inertia**2
    e = np.sqrt(np.clip(1.0 / np.asarray(r_first) ** 2 - 1.0 / r_inertia**2, 0.0, None))
    Ti = np.linalg.inv(T)
    M = Ti.T @ H0[:4, :4] @ Ti
    Pi[:4, :4] += T.T @ (e[:, None] * M * e[None, :]) @ T
    return np.asarray(Pi)


#: The smallest per-axis departure of the mass and first moments (relative, in the
#: entropic metric): the model held along that axis ("exact"; the common grid's floor is
#: 0.3 %).
_AXIS_FLOOR = 3e-4

#: The 5 % point of ½χ²₀ + ½χ²₁, the likelihood ratio of a variance component at its
#: boundary (Self & Liang 1987): a departure along one axis is kept only if twice its
#: log-evidence gain over the held model exceeds it.
_AXIS_LRT_CRIT = 2.705543454095404


def _evidence_rel_sd(
    F: Array, g: Array, u_p: Array, H0: Array, rel_max: float, T: Array
) -> tuple[float, Array]:
    """The departures from the density model, ``r_J`` for the whole pseudo-inertia and
    ``r_k`` (4,) for the mass and the first moment along each of the model's principal
    axes (the rows of ``T``), with the largest evidence (type-II maximum likelihood of
    the Gaussian prior ``N(u_p, Π⁻¹)`` on the scaled θ): first ``r_J`` and one common
    ``r_h <= r_J`` on a grid from 0.3 % to ``rel_max``; then each ``r_k`` in turn (two
    passes) on the same grid up to ``r_h``, extended down to ``_AXIS_FLOOR`` (0.03 %:
    the model held along that axis).  A model the data bear out is trusted more (HPS's
    variance), one they strain is loosened (the data's), within the stated bound.

    Axis by axis the choice is a test, not a plain maximum: one direction's evidence is
    that of a single variance component, whose maximum lies off the floor whenever the
    data's departure along it exceeds its own standard error (``s² = d² - σ²``), i.e.
    for a third of the axes the model gets exactly right, and the fit then follows about
    half of that noise.  So an axis keeps the floor unless twice the log-evidence gain of
    its best departure exceeds ``_AXIS_LRT_CRIT``, the 5 % point of the boundary
    likelihood-ratio test of a variance component (½χ²₀ + ½χ²₁, Self & Liang 1987).
    Only tighter than ``r_h`` (a loosening per axis would follow the noise), so a hidden
    insert off the CoM along a handle, which loosens ``r_h``, does not loosen the thin
    axis the data barely see."""

    def evidence(rj: float, rk: Array) -> float:
        Pi = _prior_precision(H0, rj, rk, T)
        A = F + Pi
        b = g + Pi @ u_p
        s1, ld_pi = np.linalg.slogdet(Pi)
        s2, ld_a = np.linalg.slogdet(A)
        if s1 <= 0 or s2 <= 0:
            return -np.inf
        return float(0.5 * (ld_pi - ld_a + b @ np.linalg.solve(A, b) - u_p @ Pi @ u_p))

    best, best_j, best_k = -np.inf, rel_max, np.full(4, rel_max)
    grid = np.geomspace(min(3e-3, rel_max), rel_max, 16)
    for rj in grid:
        for rh in grid[grid <= rj]:
            ev = evidence(float(rj), np.full(4, rh))
            if ev > best:
                best, best_j, best_k = ev, float(rj), np.full(4, float(rh))
    # axis by axis, only tighter than r_h, from the floor (the model held) up
    floor = min(_AXIS_FLOOR, grid[0])
    n_fine = max(int(np.rint(6 * np.log10(grid[0] / floor))), 1)
    fine = np.geomspace(floor, grid[0], n_fine + 1)[:-1]
    sub = np.concatenate([fine, grid[grid <= best_k[0]]])
    for _ in range(2):
        for k in range(4):
            evs = np.empty(sub.size)
            for i, r in enumerate(sub):
                trial = best_k.copy()
                trial[k] = r
                evs[i] = evidence(best_j, trial)
            i_best = int(np.argmax(evs))
            if 2.0 * (evs[i_best] - evs[0]) < _AXIS_LRT_CRIT:
                i_best = 0  # no significant departure along this axis: the model held
            best_k = best_k.copy()
            best_k[k] = sub[i_best]
    return best_j, best_k


def _worst(F: Array, Pi: Array, d: Array) -> str:
    """The parameters the prior misses most, by their share of the test statistic."""
    r = np.linalg.pinv(F, rcond=1e-10, hermitian=True) @ d  # θ_data - θ_prior (scaled)
    C = np.linalg.pinv(F, rcond=1e-10, hermitian=True) + np.linalg.inv(Pi)
    z = np.abs(r) / np.sqrt(np.clip(np.diag(C), 1e-300, None))
    order = np.argsort(z)[::-1][:2]
    return ", ".join(f"{PARAMETER_NAMES[i]} (z = {z[i]:.3g})" for i in order)


def parts_from_meshes(
    meshes: Sequence[tuple[str, Array, IntArray]],
) -> tuple[PartShape, ...]:
    """``PartShape`` s from ``(name, vertices, faces)`` triples.

    Parameters
    ----------
    meshes : sequence of (str, array (V, 3), array (F, 3))
        Name, vertices in r (m) and faces of each part.

    Returns
    -------
    tuple of PartShape
    """
    return tuple(PartShape(n, np.asarray(v, float), np.asarray(f, np.int64)) for n, v, f in meshes)
