"""Pareto metrics on fronts computed by hand, and hypervolume and IGD+ against pymoo (2 and 3 objectives)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobo.metrics import (
    Normalization,
    best_point_share,
    front_metrics,
    hypervolume,
    hypervolume_normalized,
    igd_plus,
    maximum_spread,
    pareto_front,
    pareto_mask,
    progression,
    spacing,
    trials_to_reach,
)

# Front (1,5), (2,3), (4,1); (3,4) and (5,5) dominated; (2,3) twice; (2,4) weakly dominated by (2,3).
POINTS = [(1, 5), (3, 4), (2, 3), (4, 1), (5, 5), (2, 3), (2, 4)]
FRONT = [(1, 5), (2, 3), (4, 1)]


def test_pareto_mask_dominated_duplicates_and_weak_dominance():
    assert pareto_mask(POINTS).tolist() == [True, False, True, True, False, False, False]


def test_pareto_front_sorted_unique():
    np.testing.assert_array_equal(pareto_front(POINTS), np.array(FRONT, dtype=float))


def test_hypervolume_by_hand():
    # slabs along f1 to r = (6, 6): [1,2) x (6-5) + [2,4) x (6-3) + [4,6) x (6-1) = 1 + 6 + 10
    assert hypervolume(POINTS, (6, 6)) == pytest.approx(17.0, abs=1e-12)
    assert hypervolume(FRONT, (6, 6)) == pytest.approx(17.0, abs=1e-12)


def test_hypervolume_single_point_and_outside_reference():
    assert hypervolume([(2, 3)], (6, 6)) == pytest.approx(12.0)
    assert hypervolume([(2, 3), (2, 3)], (6, 6)) == pytest.approx(12.0)
    assert hypervolume([(7, 1), (6, 1), (1, 6)], (6, 6)) == 0.0  # on or beyond r: nothing
    assert hypervolume([(7, 1), (2, 3)], (6, 6)) == pytest.approx(12.0)
    assert hypervolume([], (6, 6)) == 0.0


def test_spacing_by_hand():
    # nearest-neighbour distances: sqrt5, sqrt5, sqrt8; S = (sqrt8 - sqrt5) / sqrt3 (worked out in closed form)
    assert spacing(FRONT) == pytest.approx((math.sqrt(8) - math.sqrt(5)) / math.sqrt(3), rel=1e-12)
    assert spacing(FRONT) == pytest.approx(0.3419987, abs=1e-7)
    assert spacing([(1, 5), (4, 1)]) == pytest.approx(0.0)  # two points: equal distances
    assert math.isnan(spacing([(2, 3)]))
    assert math.isnan(spacing([]))


def test_maximum_spread_by_hand():
    assert maximum_spread(FRONT) == pytest.approx(5.0)  # ranges 3 and 4
    assert maximum_spread([(2, 3)]) == 0.0


def test_front_metrics_use_the_front_only():
    m = front_metrics(POINTS, (6, 6))
    assert (m.hypervolume, m.maximum_spread, m.n_points, m.n_front) == (
        pytest.approx(17.0),
        pytest.approx(5.0),
        7,
        3,
    )
    assert m.spacing == pytest.approx(spacing(FRONT))
    single = front_metrics([(2, 3), (2, 3)], (6, 6))
    assert single.n_front == 1 and math.isnan(single.spacing) and single.maximum_spread == 0.0


def test_progression_keeps_failed_trials_in_place():
    prog = progression([(1, 5), None, (4, 1)], (6, 6))
    # (1,5) alone: 5 x 1 = 5; then + (4,1): [1,4) x 1 + [4,6) x 5 = 13
    assert [p.hypervolume for p in prog] == [
        pytest.approx(5.0),
        pytest.approx(5.0),
        pytest.approx(13.0),
    ]
    assert [p.n_points for p in prog] == [1, 1, 2]


def test_trials_to_reach():
    assert trials_to_reach([1.0, 2.0, 3.0, 3.0, 5.0], 3.0) == 3
    assert trials_to_reach([1.0, 2.0], 3.0) is None
    assert trials_to_reach([3.0 - 1e-12], 3.0) == 1  # float noise counts as reached


def test_bad_input_is_an_error():
    with pytest.raises(ValueError, match="finite"):
        hypervolume([(1.0, math.nan)], (6, 6))
    with pytest.raises(ValueError, match="reference"):
        hypervolume([(1.0, 2.0)], (6,))
    with pytest.raises(ValueError, match="reference must be 3 finite numbers"):
        hypervolume([(1.0, 2.0, 3.0)], (6, 6))  # one reference value per objective
    with pytest.raises(ValueError, match="worse"):
        Normalization((0.0, 1.0), (1.0, 1.0), "config")
    with pytest.raises(ValueError, match="objectives"):
        igd_plus([(1.0, 2.0)], [(1.0, 2.0, 3.0)])
    with pytest.raises(ValueError, match="empty front"):
        Normalization.from_front([], "results")


@pytest.mark.parametrize("seed", range(5))
def test_hypervolume_matches_pymoo(seed):
    from pymoo.indicators.hv import HV

    rng = np.random.default_rng(seed)
    F = rng.uniform(0, 10, size=(int(rng.integers(1, 40)), 2))
    F = np.vstack([F, F[:3]])  # duplicates too
    ref = np.array([9.0, 9.5])  # some points lie beyond it
    inside = F[np.all(F < ref, axis=1)]
    expected = HV(ref_point=ref)(inside) if len(inside) else 0.0
    assert hypervolume(F, ref) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_pareto_front_matches_pymoo():
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    rng = np.random.default_rng(7)
    F = np.round(rng.uniform(0, 5, size=(60, 2)), 1)  # rounding makes ties and duplicates
    first = NonDominatedSorting().do(F, only_non_dominated_front=True)
    expected = np.unique(F[first], axis=0)
    np.testing.assert_array_equal(pareto_front(F), expected[np.lexsort(expected.T[::-1])])


def test_hypervolume_3d_by_hand():
    # one box: (4-1)(4-2)(4-3) = 6
    assert hypervolume([(1, 2, 3)], (4, 4, 4)) == pytest.approx(6.0)
    # two boxes of volume 2x2x1 = 4 and 1x1x2 = 2 overlapping in [2,3]^3 = 1: 4 + 2 - 1
    assert hypervolume([(1, 1, 2), (2, 2, 1)], (3, 3, 3)) == pytest.approx(5.0)
    # a dominated point and a point beyond r add nothing
    assert hypervolume([(1, 1, 2), (2, 2, 1), (2, 2, 2), (0, 0, 3)], (3, 3, 3)) == pytest.approx(
        5.0
    )


@pytest.mark.parametrize("seed", range(5))
def test_hypervolume_3d_matches_pymoo(seed):
    from pymoo.indicators.hv import HV

    rng = np.random.default_rng(100 + seed)
    F = rng.uniform(0, 10, size=(int(rng.integers(1, 30)), 3))
    F = np.vstack([F, F[:2]])
    ref = np.array([9.0, 9.5, 8.0])
    inside = F[np.all(F < ref, axis=1)]
    expected = HV(ref_point=ref)(inside) if len(inside) else 0.0
    assert hypervolume(F, ref) == pytest.approx(expected, rel=1e-10, abs=1e-12)


def test_normalized_hypervolume_by_hand():
    # front (2 deg, 10 W), (4 deg, 0 W): ideal (2, 0), nadir (4, 10) -> (0, 1), (1, 0); reference 1.1:
    # [0, 1) x (1.1 - 1) + [1, 1.1) x 1.1 = 0.1 + 0.11
    norm = Normalization((2.0, 0.0), (4.0, 10.0), "config")
    assert norm.reference == (1.1, 1.1)
    assert norm.raw_reference == pytest.approx((4.2, 11.0))
    assert hypervolume_normalized([(2, 10), (4, 0)], norm) == pytest.approx(0.21)
    assert hypervolume_normalized([(2, 10), (4, 0), (5, 5)], norm) == pytest.approx(0.21)
    # the ideal point alone dominates the whole box: 1.1^2
    assert hypervolume_normalized([(2, 0)], norm) == pytest.approx(1.21)
    # from a front: the ideal and nadir are its extremes
    f = Normalization.from_front([(2, 10), (4, 0), (5, 5)], "reference front")
    assert (f.ideal, f.nadir) == ((2.0, 0.0), (4.0, 10.0))
    one = Normalization.from_front([(3, 7)], "results")  # no range: unit range, and says so
    assert one.nadir == (4.0, 8.0) and len(one.notes) == 2
    three = Normalization((0, 0, 0), (1, 2, 4), "config")
    assert hypervolume_normalized([(0, 0, 0)], three) == pytest.approx(1.1**3)


def test_igd_plus_by_hand():
    # Z = (0,1), (1,0); A = (0.5, 0.5): d+ = sqrt(0.5^2 + 0) = 0.5 to both
    assert igd_plus([(0.5, 0.5)], [(0, 1), (1, 0)]) == pytest.approx(0.5)
    # A containing the reference front: 0; dominating it: 0 as well (d+ ignores being better)
    assert igd_plus([(0, 1), (1, 0)], [(0, 1), (1, 0)]) == 0.0
    assert igd_plus([(-1, -1)], [(0, 1), (1, 0)]) == 0.0
    # A = (0, 1) only: 0 for z1; for z2 = (1, 0): max(0-1, 0) = 0, max(1-0, 0) = 1 -> 1; mean 0.5
    assert igd_plus([(0, 1)], [(0, 1), (1, 0)]) == pytest.approx(0.5)
    assert math.isnan(igd_plus([], [(0, 1)]))


@pytest.mark.parametrize("m", [2, 3])
def test_igd_plus_matches_pymoo(m):
    from pymoo.indicators.igd_plus import IGDPlus

    rng = np.random.default_rng(m)
    for _ in range(5):
        Z = rng.uniform(0, 5, size=(int(rng.integers(1, 25)), m))
        A = rng.uniform(0, 6, size=(int(rng.integers(1, 25)), m))
        assert igd_plus(A, Z) == pytest.approx(float(IGDPlus(Z)(A)), rel=1e-12)


def test_best_point_share_by_hand():
    # HV 17 (above); the lowest-error front point (1, 5) alone dominates (6-1)(6-5) = 5
    assert best_point_share(POINTS, (6, 6)) == pytest.approx(5 / 17)
    assert best_point_share([(2, 3)], (6, 6)) == pytest.approx(1.0)
    assert math.isnan(best_point_share([(7, 7)], (6, 6)))


def test_front_metrics_with_normalization_and_reference_front():
    norm = Normalization((1.0, 1.0), (4.0, 5.0), "config")
    m = front_metrics(POINTS, (6, 6), norm, FRONT)
    Zf = (np.array(FRONT) - 1.0) / np.array([3.0, 4.0])
    assert m.igd_plus == 0.0  # the points include the reference front
    # normalized front (0,1), (1/3,1/2), (1,0), reference 1.1: slabs 1/3*0.1 + 2/3*0.6 + 0.1*1.1
    assert m.hypervolume_normalized == pytest.approx(1 / 3 * 0.1 + 2 / 3 * 0.6 + 0.1 * 1.1)
    assert m.hypervolume_normalized == pytest.approx(hypervolume(Zf, (1.1, 1.1)))
    assert m.best_point_share == pytest.approx(5 / 17)
    prog = progression([(4, 1), None, (1, 5)], (6, 6), norm, FRONT)
    # after (4, 1) alone, normalized (1, 0): IGD+ to (0,1) = 1, to (1/3, 1/2) = 2/3, to (1, 0) = 0
    assert prog[0].igd_plus == pytest.approx((1 + 2 / 3) / 3)
    assert prog[1].igd_plus == prog[0].igd_plus
    assert math.isnan(front_metrics(POINTS, (6, 6)).hypervolume_normalized)


def test_trials_to_reach_lower_is_better():
    assert trials_to_reach([0.5, 0.3, 0.1], 0.3, lower_is_better=True) == 2
    assert trials_to_reach([0.5, 0.4], 0.3, lower_is_better=True) is None
