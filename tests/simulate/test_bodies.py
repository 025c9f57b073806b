from __future__ import annotations

import numpy as np

from phri_analysis.dynamics import check_consistency
from phri_analysis.simulate import paper_plate, random_carried_object


def test_paper_plate_is_the_papers_values() -> None:
    plate = paper_plate()
    assert plate.mass_kg == 3.16
    np.testing.assert_array_equal(plate.com_m, [0.324, 0.0, 0.004])
    assert check_consistency(plate.theta).consistent


def test_carried_objects_are_realisable_and_span_the_grasps() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        body = random_carried_object(rng, span_m=0.775)
        assert check_consistency(body.theta).consistent
        assert 1.5 <= body.mass_kg <= 8.0
        # the CoM lies between the two grasps, near the line joining them
        assert 0.0 < body.com_m[0] < 0.775
        assert np.all(np.abs(body.com_m[1:]) < 0.1)
        # a board at least 0.6 x the span long: the largest moment about the CoM
        # exceeds that of a thin rod of that length carrying 1/2 the mass
        moments = np.linalg.eigvalsh(body.inertia_com_kg_m2)
        assert moments[-1] > 0.5 * body.mass_kg * (0.6 * 0.775) ** 2 / 12 * 0.5
