"""Objects to carry: the paper's plate and random rigid bodies."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from phri_analysis.dynamics import InertialParameters, check_consistency, inertia_from_vector

__all__ = ["PAPER_PLATE_J_VEC", "paper_plate", "random_body"]

#: ``J' = [J_xx, J_xy, J_xz, J_yy, J_yz, J_zz]`` about r (kg m², V-A).
PAPER_PLATE_J_VEC: tuple[float, ...] = (0.0235, 0.0, 0.005, 0.458, 0.0, 0.48)


def paper_plate() -> InertialParameters:
    """The paper's wooden plate with its couplings (V-A), referred to ``r``.

    ``m = 3.16`` kg, ``c = [0.324, 0, 0.004]`` m, ``J'`` as printed.  These
    values are physically consistent as they stand (pseudo-inertia positive
    definite, smallest eigenvalue ≈ 4e-5 kg m²; principal moments about the CoM
    ≈ [0.0228, 0.1262, 0.1489] kg m², a thin plate close to the triangle
    inequality's edge), so they are used unchanged.
    """
    body = InertialParameters(
        3.16, np.array([0.324, 0.0, 0.004]), inertia_from_vector(PAPER_PLATE_J_VEC)
    )
    # a guard against an edit that breaks the values: fail loudly at first use
    if not check_consistency(body.theta):  # pragma: no cover - constants
        msg = "paper plate parameters are not physically consistent"
        raise RuntimeError(msg)
    return body


def random_body(
    rng: np.random.Generator,
    *,
    mass_range_kg: tuple[float, float] = (0.5, 8.0),
    size_range_m: tuple[float, float] = (0.05, 0.7),
    com_range_m: float = 0.5,
) -> InertialParameters:
    """A random, physically consistent body: a rotated solid box with an offset CoM.

    The CoM is placed uniformly in ``±com_range_m`` per axis of ``r``.
    """
    mass = float(rng.uniform(*mass_range_kg))
    d = rng.uniform(*size_range_m, size=3)
    moments = (
        mass
        / 12.0
        * np.array([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2, d[0] ** 2 + d[1] ** 2])
    )
    R = Rotation.random(random_state=rng).as_matrix()
    com = rng.uniform(-com_range_m, com_range_m, size=3)
    return InertialParameters.from_com_inertia(mass, com, R @ np.diag(moments) @ R.T)
