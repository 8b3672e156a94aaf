"""The per-weight steps over the simplex (mobo.strategies.simplex) on hand-made fronts."""

from __future__ import annotations

import math

import pytest
from mobo_helpers import make_study

from mobo.objectives import simplex_distance
from mobo.strategies import Observed
from mobo.strategies.simplex import (
    Points,
    corner_weights_simplex,
    front_pairs,
    select_corner,
    select_fill,
    select_gap,
    select_vertex,
    suggest_points,
)
from mobo.study import Study

E1, E2, E3 = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
# Normalized by the front's range (10, 10, 5): e1 -> (0, 1, 1), e2 -> (1, 0, 1), e3 -> (1/2, 1/2, 0);
# |e1 e2| = sqrt 2 is the largest distance, |e1 e3| = |e2 e3| = sqrt 1.5.
VERTICES = Points(done=((E1, (0.0, 10.0, 5.0)), (E2, (10.0, 0.0, 5.0)), (E3, (5.0, 5.0, 0.0))))


def test_vertices_first_in_objective_order_skipping_tried_and_pending():
    assert select_vertex(Points(), 3, 0.05).point == E1
    assert select_vertex(Points(), 3, 0.05).generator == "extremes"
    assert select_vertex(Points(failed=(E1,)), 3, 0.05).point == E2  # a failed vertex is tried
    assert select_vertex(Points(pending=(E1, E2)), 3, 0.05).point == E3
    assert select_vertex(VERTICES, 3, 0.05) is None
    # a vertex within min_spacing of a pending trial waits
    assert (
        select_vertex(Points(done=VERTICES.done[:2], pending=((0.0, 0.02, 0.98),)), 3, 0.05) is None
    )


def test_gap_bisects_the_farthest_front_neighbours():
    pairs = front_pairs(VERTICES)
    assert [round(d, 12) for d, *_ in pairs] == [
        round(math.sqrt(2), 12),
        round(math.sqrt(1.5), 12),
        round(math.sqrt(1.5), 12),
    ]
    s = select_gap(VERTICES, 0.05)
    assert s.generator == "gap" and s.point == pytest.approx((0.5, 0.5, 0.0))
    assert s.extra["gap"] == pytest.approx(math.sqrt(2))
    # with that midpoint pending, the next gap is the midpoint of a pair with e3
    nxt = select_gap(VERTICES.plus_pending(s.point), 0.05)
    assert nxt.point in [pytest.approx((0.5, 0.0, 0.5)), pytest.approx((0.0, 0.5, 0.5))]
    # a dominated trial is not on the front: it neither forms a gap nor blocks one far from it
    dominated = Points(done=(*VERTICES.done, ((0.1, 0.1, 0.8), (11.0, 11.0, 6.0))))
    assert select_gap(dominated, 0.05).point == pytest.approx((0.5, 0.5, 0.0))


def test_gap_keeps_min_spacing_from_tried_weights():
    near = VERTICES.plus_pending((0.48, 0.52, 0.0))  # 0.02 from the first midpoint
    s = select_gap(near, 0.05)
    assert simplex_distance(s.point, (0.5, 0.5, 0.0)) > 0.4
    assert min(simplex_distance(s.point, t) for t in near.tried) >= 0.05 - 1e-9
    assert select_gap(Points(done=VERTICES.done[:1]), 0.05) is None  # one point: no pair


def test_corner_weights_of_three_symmetric_planes():
    """Trials at the vertices with costs w.z = 1 - w_j: the CCS value is f(w) = 1 - max(w).

    Its upper surface has a corner at the centre (f = 2/3) and one at each edge midpoint
    (f = 1/2); the known values at the vertices are 0, so the optimistic bound is f itself.
    """
    done = [(E1, (0.0, 1.0, 1.0)), (E2, (1.0, 0.0, 1.0)), (E3, (1.0, 1.0, 0.0))]
    corners = corner_weights_simplex(done, (1.0, 1.0, 1.0))
    assert len(corners) == 4
    assert corners[0].weights == pytest.approx((1 / 3, 1 / 3, 1 / 3))
    assert corners[0].improvement == pytest.approx(2 / 3)
    assert len(corners[0].between) == 3  # all three trials meet there
    mids = sorted(tuple(round(x, 9) for x in c.weights) for c in corners[1:])
    assert mids == [(0.0, 0.5, 0.5), (0.5, 0.0, 0.5), (0.5, 0.5, 0.0)]
    assert [c.improvement for c in corners[1:]] == pytest.approx([0.5, 0.5, 0.5])
    # the raw objectives are divided by the scale first: the same corners in other units
    scaled = corner_weights_simplex([(w, tuple(90 * x for x in z)) for w, z in done], (90, 90, 90))
    assert scaled[0].weights == pytest.approx(corners[0].weights)


def test_corner_weight_of_two_objectives_is_where_the_lines_cross():
    # costs 0.1 + 0.8 a and 0.8 - 0.6 a cross at a = 1/2 (value 0.5); the chord of the known
    # values f(0) = 0.1, f(1) = 0.2 is 0.15 there: bound 0.35
    done = [((1.0, 0.0), (0.1, 0.9)), ((0.0, 1.0), (0.8, 0.2))]
    (c,) = corner_weights_simplex(done, (1.0, 1.0))
    assert c.weights == pytest.approx((0.5, 0.5)) and c.improvement == pytest.approx(0.35)


def test_corner_selection_skips_corners_near_tried_weights():
    done = ((E1, (0.0, 1.0, 1.0)), (E2, (1.0, 0.0, 1.0)), (E3, (1.0, 1.0, 0.0)))
    s = select_corner(Points(done=done), (1.0, 1.0, 1.0), 0.05)
    assert s.generator == "corner" and s.point == pytest.approx((1 / 3, 1 / 3, 1 / 3))
    assert s.extra["improvement_bound"] == pytest.approx(2 / 3)
    s2 = select_corner(Points(done=done, failed=((0.34, 0.33, 0.33),)), (1.0, 1.0, 1.0), 0.05)
    assert s2.extra["improvement_bound"] == pytest.approx(0.5)  # an edge midpoint next


def test_fill_takes_the_lattice_point_farthest_from_every_tried_weight():
    # min_spacing 0.5: the lattice of resolution 4; from the three vertices, a point is
    # 1 - max(w) away, largest (1/2) where the largest weight is 1/2
    s = select_fill(VERTICES, 3, 0.5)
    assert s.generator == "fill" and s.extra["clearance"] == pytest.approx(0.5)
    assert max(s.point) == pytest.approx(0.5)
    assert select_fill(Points(), 3, 0.5).extra["clearance"] is None  # nothing tried yet
    # two objectives, pending at 0, 1/2 and 1 with min_spacing 1/2: every free lattice point
    # (1/4, 3/4) is 1/4 from a pending trial, so the strategy waits
    pending = Points(pending=((1.0, 0.0), (0.5, 0.5), (0.0, 1.0)))
    assert select_fill(pending, 2, 0.5) is None


def test_suggestions_at_once_treat_each_other_as_pending():
    def step(obs):
        return select_vertex(obs, 3, 0.05) or select_gap(obs, 0.05)

    out = suggest_points(Points(), 4, step)
    assert [s.point for s in out[:3]] == [E1, E2, E3]
    assert len(out) == 3  # no front yet: the fourth waits
    two = suggest_points(VERTICES, 2, step)
    assert two[0].point == pytest.approx((0.5, 0.5, 0.0))
    assert simplex_distance(two[0].point, two[1].point) >= 0.05


def test_infeasible_trials_are_tried_but_not_on_the_front(tmp_path):
    """A completed trial that violates a constraint (here: lacks the constrained metric)
    counts as failed for the per-weight strategies, in 2 and in k objectives."""
    entries = [(0.0, "x", (2.0, 63.0)), (1.0, "x", (18.0, 3.0)), (0.5, "x", None)]
    make_study(tmp_path / "c", "extremes", entries, constraints=("current_peak_a <= 1.8",))
    recs = Study.load(tmp_path / "c").records()
    assert [r.feasible for r in recs] == [False, False, None]
    assert recs[0].violations == ("current_peak_a missing",)
    obs = Observed.of(recs)
    assert obs.done == () and obs.failed == (0.0, 1.0) and obs.pending == (0.5,)
    pts = Points.of(recs)
    assert (
        pts.done == () and pts.failed == ((1.0, 0.0), (0.0, 1.0)) and pts.pending == ((0.5, 0.5),)
    )
