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


def guarded(script, objectives=THREE, lookahead=0):
    return GuardedStrategy(Scripted(script), objectives, 0.05, lookahead)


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


def _cfg(**fields):
    base = {"objectives": THREE, "reference_point": REF3, "fmu": "x.fmu"}
    return StudyConfig(**{**base, **fields})


def test_the_guard_needs_constraints_and_the_tracking_objective():
    with pytest.raises(StudyConfigError, match="feasibility_guard.*constraints"):
        _cfg(strategy="ols", feasibility_guard="monotone")
    with pytest.raises(StudyConfigError, match="feasibility_guard.*one of none, monotone"):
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
    assert c.identity()["feasibility_guard"] == "monotone"
    assert "feasibility_guard" not in _cfg(strategy=strategy).identity()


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
