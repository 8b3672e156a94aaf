"""The monotone feasibility guard (``feasibility_guard = "monotone"``, mobo.strategies.guard)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mobo.config import StudyConfig, StudyConfigError
from mobo.objectives import simplex_distance
from mobo.strategies import GuardedStrategy, Strategy, Suggestion, make_strategy
from mobo.strategies.guard import effort_axes, raise_onto

THREE = ("tracking_error_deg", "power_w", "voltage_tv_v_per_s")
TWO = ("tracking_error_deg", "power_w")
REF3 = (22.0, 105.6, 528.0)


@dataclass(frozen=True)
class Rec:
    """What the guard reads of a trial record."""

    trial_id: str
    weights: tuple[float, ...]
    feasible: bool | None


class Scripted(Strategy):
    """Returns its script's first ``n`` suggestions (and records what it was asked)."""

    name = "scripted"

    def __init__(self, script):
        self.script, self.asked = list(script), []

    def suggest(self, records, n):
        self.asked.append(n)
        return self.script[:n]


def guarded(script, objectives=THREE, lookahead=0, refute=False):
    return GuardedStrategy(Scripted(script), objectives, 0.05, lookahead, refute)


def test_effort_axes_are_every_objective_but_the_tracking_error():
    assert effort_axes(THREE) == (1, 2)
    assert effort_axes(TWO) == (1,)
    assert effort_axes(("power_w", "tracking_error_deg")) == (0,)


def test_raising_onto_a_certified_set_by_hand():
    ax = (1, 2)
    # both effort weights below f's: raised to f's exactly, tracking gets the rest
    assert raise_onto((0.9, 0.03, 0.07), (0.5, 0.1, 0.4), ax) == pytest.approx((0.5, 0.1, 0.4))
    # wear raised 0.1 -> 0.8, energy 0.9 gives the excess 0.7 back (down to 0.2), tracking 0
    assert raise_onto((0.0, 0.9, 0.1), (0.2, 0.0, 0.8), ax) == pytest.approx((0.0, 0.2, 0.8))
    # one raised, one already above: only the raised one moves, tracking shrinks
    assert raise_onto((0.7, 0.3, 0.0), (0.6, 0.1, 0.3), ax) == pytest.approx((0.4, 0.3, 0.3))
    # two objectives: alpha raised to f's alpha
    assert raise_onto((0.8, 0.2), (0.7, 0.3), (1,)) == pytest.approx((0.7, 0.3))
    # a certified point is its own raise
    assert raise_onto((0.2, 0.5, 0.3), (0.5, 0.2, 0.3), ax) == pytest.approx((0.2, 0.5, 0.3))


def test_certified_suggestions_and_unguided_ones_pass_unchanged():
    recs = [Rec("0000", (1.0, 0.0, 0.0), False), Rec("0001", (0.5, 0.3, 0.2), True)]
    ok = Suggestion.at((0.4, 0.3, 0.3), "corner")  # energy 0.3 >= 0.3, wear 0.3 >= 0.2
    sobol = Suggestion.at((0.9, 0.05, 0.05), "Sobol")  # uncertified, but not guided
    fill = Suggestion.at((0.8, 0.2, 0.0), "fill")
    assert guarded([ok, sobol, fill]).suggest(recs, 3) == [ok, sobol, fill]


def test_nothing_is_moved_before_a_feasible_trial_is_known():
    recs = [Rec("0000", (1.0, 0.0, 0.0), False), Rec("0001", (0.5, 0.5, 0.0), None)]
    s = Suggestion.at((0.9, 0.1, 0.0), "BoTorch")
    g = guarded([s], lookahead=8)
    assert g.suggest(recs, 1) == [s] and g.inner.asked == [1]


def test_a_refused_suggestion_gives_way_to_the_strategys_next_certified_one():
    recs = [Rec("0000", (0.5, 0.3, 0.2), True)]
    bad = Suggestion.at((0.9, 0.05, 0.05), "corner")
    good = Suggestion.at((0.3, 0.4, 0.3), "gap")
    g = guarded([bad, good], lookahead=8)
    assert g.suggest(recs, 1) == [good]
    assert g.inner.asked == [9]


def test_a_refused_suggestion_without_alternatives_moves_to_the_nearest_free_certified_point():
    """By hand: f = (0.5, 0.3, 0.2) certifies energy >= 0.3 and wear >= 0.2. Raising
    c = (0.8, 0.1, 0.1) onto it gives f itself, which is tried. The nearest free points of the
    0.05 lattice are (0.45, 0.35, 0.2) and (0.45, 0.3, 0.25), both 0.35 from c in total
    variation and 0.05 from f; the tie goes to the smaller wear weight."""
    recs = [Rec("0000", (1.0, 0.0, 0.0), False), Rec("0003", (0.5, 0.3, 0.2), True)]
    c = Suggestion.at((0.8, 0.1, 0.1), "BoTorch", {"acqf": "x"})
    (m,) = guarded([c]).suggest(recs, 1)
    assert m.point == pytest.approx((0.45, 0.35, 0.2))
    assert m.generator == "BoTorch" and m.alpha == pytest.approx(0.35)
    assert m.extra["acqf"] == "x"
    assert m.extra["guard"] == {"from": [0.8, 0.1, 0.1], "certified_by": "0003", "free": True}
    assert simplex_distance(m.point, c.point) == pytest.approx(0.35)


def test_two_objectives_move_alpha_up_to_a_feasible_alpha():
    recs = [Rec("0000", (1.0, 0.0), False), Rec("0001", (0.6, 0.4), True)]
    (m,) = guarded([Suggestion(0.1, "gap")], TWO).suggest(recs, 1)
    # alpha 0.4 is tried: the nearest free certified alpha is 0.45
    assert m.weights is None and m.alpha == pytest.approx(0.45)


def test_two_suggestions_of_one_call_keep_their_spacing():
    """alpha 0.5 is feasible and tried: alpha >= 0.5 is certified; 0.55 is the nearest free
    alpha for the first, and, 0.55 then pending, 0.6 for the second."""
    recs = [Rec("0000", (0.5, 0.5), True)]
    out = guarded([Suggestion(0.1, "gap"), Suggestion(0.2, "gap")], TWO).suggest(recs, 2)
    assert [s.alpha for s in out] == pytest.approx([0.55, 0.6])


def test_under_a_monotone_constraint_every_guided_suggestion_is_feasible():
    """The guard's promise: when feasibility is monotone in the effort weights (here the
    true rule is 2 * energy + wear >= 0.6), a guided suggestion it lets through or moves is
    feasible whenever a feasible trial is known, whatever the strategy asked for."""
    rng = np.random.default_rng(7)

    def truly_feasible(w):
        return 2 * w[1] + w[2] >= 0.6 - 1e-12

    moved = repeats = 0
    for _ in range(200):
        pts = rng.dirichlet((1, 1, 1), size=int(rng.integers(1, 6)))
        recs = [Rec(f"{i:04d}", tuple(p), truly_feasible(p)) for i, p in enumerate(pts)]
        asks = [Suggestion.at(tuple(p), "BoTorch") for p in rng.dirichlet((1, 1, 1), size=3)]
        out = guarded(asks).suggest(recs, 3)
        assert len(out) == 3
        if not any(r.feasible for r in recs):
            assert out == asks
            continue
        for s, a in zip(out, asks, strict=True):
            certified = any(
                r.feasible and s.point[1] >= r.weights[1] and s.point[2] >= r.weights[2]
                for r in recs
            )
            moved += s is not a
            repeats += "guard" in s.extra and not s.extra["guard"]["free"]
            assert certified and truly_feasible(s.point)
    assert moved > 50 and repeats > 0  # the check above saw both kinds of move


def test_unrefuted_also_refuses_what_an_infeasible_trial_refutes():
    """By hand: f = (0.8, 0.1, 0.1) is feasible, g = (0.5, 0.1, 0.4) infeasible.
    c = (0.6, 0.1, 0.3) is certified by f (energy 0.1 >= 0.1, wear 0.3 >= 0.1) and refuted by
    g (energy 0.1 <= 0.1, wear 0.3 <= 0.4). On the 0.05 lattice the certified, unrefuted points
    0.05 from c are (0.55, 0.15, 0.3) and (0.6, 0.15, 0.25) (energy above g's); (0.55, 0.1,
    0.35) and (0.65, 0.1, 0.25) are refuted, those with energy 0.05 uncertified. The tie goes
    to the smaller wear weight."""
    recs = [Rec("0000", (0.8, 0.1, 0.1), True), Rec("0001", (0.5, 0.1, 0.4), False)]
    c = Suggestion.at((0.6, 0.1, 0.3), "BoTorch")
    assert guarded([c]).suggest(recs, 1) == [c]  # monotone: certified, so kept
    (m,) = guarded([c], refute=True).suggest(recs, 1)
    assert m.point == pytest.approx((0.6, 0.15, 0.25))
    assert m.extra["guard"] == {"from": [0.6, 0.1, 0.3], "certified_by": "0000", "free": True}
    # a certified point that no infeasible trial refutes passes (energy above g's)
    ok = Suggestion.at((0.5, 0.2, 0.3), "gap")
    assert guarded([ok], refute=True).suggest(recs, 1) == [ok]


def test_unrefuted_falls_back_to_the_certified_set_when_all_of_it_is_refuted():
    """f = (0.5, 0.5, 0.0) certifies energy >= 0.5; g = (0.0, 1.0, 0.0), infeasible, refutes
    every w with wear 0: all of f's certified set on that edge, but not the points with wear.
    The move goes off the edge. Infeasible trials at (0, e, 1 - e) for e = 0.5, 0.55, ..., 1
    refute every certified point of the 0.05 lattice and f itself; the move is then the
    monotone guard's."""
    c = Suggestion.at((0.9, 0.1, 0.0), "corner")
    recs = [Rec("0000", (0.5, 0.5, 0.0), True), Rec("0001", (0.0, 1.0, 0.0), False)]
    (m,) = guarded([c], refute=True).suggest(recs, 1)
    assert m.point[2] > 0 and m.point[1] >= 0.5 - 1e-12
    edge = [Rec(f"{10 + i:04d}", (0.0, 0.5 + i / 20, 0.5 - i / 20), False) for i in range(11)]
    (a,) = guarded([c], refute=True).suggest([*recs, *edge], 1)
    (b,) = guarded([c]).suggest([*recs, *edge], 1)
    assert a.point == b.point and a.extra["guard"] == b.extra["guard"]


def test_under_a_monotone_constraint_unrefuted_moves_stay_feasible_and_unrefuted():
    """With a truly monotone rule nothing feasible is ever refuted, so ``unrefuted`` keeps the
    monotone guard's promise; every point it lets through is unrefuted."""
    rng = np.random.default_rng(11)

    def truly_feasible(w):
        return 2 * w[1] + w[2] >= 0.6 - 1e-12

    for _ in range(100):
        pts = rng.dirichlet((1, 1, 1), size=int(rng.integers(2, 7)))
        recs = [Rec(f"{i:04d}", tuple(p), truly_feasible(p)) for i, p in enumerate(pts)]
        asks = [Suggestion.at(tuple(p), "BoTorch") for p in rng.dirichlet((1, 1, 1), size=2)]
        out = guarded(asks, refute=True).suggest(recs, 2)
        if not any(r.feasible for r in recs):
            continue
        for s in out:
            assert truly_feasible(s.point)
            assert not any(
                r.feasible is False
                and s.point[1] <= r.weights[1] + 1e-12
                and s.point[2] <= r.weights[2] + 1e-12
                for r in recs
            )


def _cfg(**fields):
    base = {"objectives": THREE, "reference_point": REF3, "fmu": "x.fmu"}
    return StudyConfig(**{**base, **fields})


def test_the_guard_needs_constraints_and_the_tracking_objective():
    with pytest.raises(StudyConfigError, match="feasibility_guard.*constraints"):
        _cfg(strategy="ols", feasibility_guard="monotone")
    with pytest.raises(
        StudyConfigError, match="feasibility_guard.*one of none, monotone, unrefuted"
    ):
        _cfg(
            strategy="ols", feasibility_guard="lipschitz", constraints=("saturation_share <= 0.1",)
        )
    with pytest.raises(StudyConfigError, match="feasibility_guard.*tracking_error_deg"):
        _cfg(
            strategy="ols",
            objectives=("power_w", "voltage_tv_v_per_s"),
            reference_point=(105.6, 528.0),
            feasibility_guard="monotone",
            constraints=("saturation_share <= 0.1",),
        )


@pytest.mark.parametrize("strategy", ["mobo", "mobo-extremes", "extremes", "ols"])
def test_guided_strategies_are_wrapped_and_identify_the_guard(strategy):
    c = _cfg(
        strategy=strategy, feasibility_guard="monotone", constraints=("saturation_share <= 0.1",)
    )
    s = make_strategy(c, REF3)
    assert isinstance(s, GuardedStrategy) and s.name == strategy
    # Ax's batches are joint: no lookahead there
    assert s.lookahead == (0 if strategy.startswith("mobo") else 8)
    assert c.identity()["feasibility_guard"] == "monotone" and not s.refute
    assert "feasibility_guard" not in _cfg(strategy=strategy).identity()
    u = c.replace(feasibility_guard="unrefuted")
    assert make_strategy(u, REF3).refute and u.identity()["feasibility_guard"] == "unrefuted"


@pytest.mark.parametrize("strategy", ["grid", "grid-coarse"])
def test_strategies_without_guided_suggestions_ignore_the_guard(strategy):
    c = _cfg(
        strategy=strategy,
        budget=66,
        grid_points=11,
        feasibility_guard="monotone",
        constraints=("saturation_share <= 0.1",),
    )
    assert not isinstance(make_strategy(c, REF3), GuardedStrategy)
    assert "feasibility_guard" not in c.identity()
