"""Shared fixtures: seeded generators and random rigid bodies."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

#: Third-party recordings (../shared/testdata beside the repository, or $PHRI_TESTDATA).
TESTDATA = Path(
    os.environ.get("PHRI_TESTDATA", Path(__file__).resolve().parents[2] / "shared" / "testdata")
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


def random_body(rng: np.random.Generator) -> tuple[float, np.ndarray, np.ndarray]:
    """A physically valid (mass, com, inertia about the CoM) from a random box."""
    from scipy.spatial.transform import Rotation

    mass = float(rng.uniform(0.5, 10.0))
    dims = rng.uniform(0.05, 0.8, size=3)
    moments = (
        mass
        / 12.0
        * np.array(
            [dims[1] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[1] ** 2]
        )
    )
    R = Rotation.random(random_state=rng).as_matrix()
    return mass, rng.uniform(-0.5, 0.5, size=3), R @ np.diag(moments) @ R.T
