"""The paper's two-objective path is unchanged by k objectives: the same alphas, and old studies resume.

The literals below are the specification of "unchanged": the alphas (and generators) that
seeded fake sweeps suggested on commit ed5f2e9, main before objectives, weights and
constraints existed, computed there with the same config, the same budgets and that
commit's fake trial (whose objectives on the paper's edge are the fake trial's of today).
"""

from __future__ import annotations

import json
import shutil
import sys

import pytest
from mobo_helpers import FAKE_TRIAL

from mobo.config import StudyConfig
from mobo.strategies import BO_OPTIMIZER_ENV
from mobo.study import Study
from mobo.sweep import run_sweep

E, G, C = "extremes", "gap", "corner"
# (strategy, budget, failing trial ids) -> [(alpha, generator), ...] on ed5f2e9, seed 3, n_sobol 3
BEFORE = {
    ("grid", 11, ()): [(k / 10, "grid") for k in range(11)],
    ("grid-coarse", 11, ()): [
        (a, "grid") for a in (0.0, 1.0, 0.5, 0.2, 0.7, 0.3, 0.8, 0.1, 0.4, 0.6, 0.9)
    ],
    ("extremes", 11, ()): [(0.0, E), (1.0, E)]
    + [(a, G) for a in (0.5, 0.25, 0.75, 0.125, 0.875, 0.375, 0.625, 0.0625, 0.9375)],
    ("ols", 11, ()): [
        (0.0, E),
        (1.0, E),
        (0.22145328719723184, C),
        (0.3085622191567533, C),
        (0.093018961336635, C),
        (0.6542811095783767, G),
        (0.5764650095074486, C),
        (0.8271405547891884, G),
        (0.44829773509828125, C),
        (0.1476144883308499, C),
        (0.7504120987264727, C),
    ],
    ("extremes", 9, ("0003",)): [(0.0, E), (1.0, E)]
    + [(a, G) for a in (0.5, 0.25, 0.125, 0.75, 0.375, 0.875, 0.1875)],
    ("ols", 9, ("0002",)): [
        (0.0, E),
        (1.0, E),
        (0.22145328719723184, C),
        (0.610726643598616, G),
        (0.11114445532231006, C),
        (0.5406455008211671, C),
        (0.27845698560655846, C),
        (0.16478629965079605, C),
        (0.8053633217993079, G),
    ],
    ("mobo", 8, ()): [
        (0.06846512854099274, "Sobol"),
        (0.5890090558677912, "Sobol"),
        (0.7589883618056774, "Sobol"),
        (0.33097218098924525, "BoTorch"),
        (0.45863442948708455, "BoTorch"),
        (1.0, "BoTorch"),
        (0.21444584243262615, "BoTorch"),
        (0.8639239308192814, "BoTorch"),
    ],
    ("mobo-extremes", 7, ()): [
        (0.0, E),
        (1.0, E),
        (0.4831281353544195, "BoTorch"),
        (0.3079804450272999, "BoTorch"),
        (0.6876993077132617, "BoTorch"),
        (0.8185809779799812, "BoTorch"),
        (0.17603427250715692, "BoTorch"),
    ],
}
SLOW = {"mobo", "mobo-extremes"}  # real Ax at every suggestion
#: How far a BoTorch alpha may be from its literal. Ax's GP fit and acquisition optimization
#: round differently where torch's CPU kernels differ (seen: 5e-13 at the first BoTorch trial
#: on another x86 CPU, grown to 1.2e-3 by the eighth, as each suggestion feeds the next fit);
#: a fifth of the default min_spacing (0.05), far below what a changed acquisition moves.
BOTORCH_ABS = 0.01


def _config(tmp_path, strategy: str, budget: int, fail_ids=()) -> StudyConfig:
    fmu = tmp_path / "dummy.fmu"
    fmu.write_bytes(b"not really an FMU")
    return StudyConfig(
        strategy=strategy,
        budget=budget,
        n_sobol=3,
        seed=3,
        trial_command=(sys.executable, str(FAKE_TRIAL), "{trial_dir}"),
        fmu=str(fmu),
        train={"fake": {"fail_ids": list(fail_ids)}} if fail_ids else {"fake": {}},
        reference_point=(22.0, 105.6),
    )


@pytest.mark.parametrize(
    "case",
    [
        pytest.param(
            key, id=f"{key[0]}-{key[1]}", marks=[pytest.mark.slow] if key[0] in SLOW else []
        )
        for key in BEFORE
    ],
)
def test_two_objective_sweeps_suggest_what_they_did_before(tmp_path, case, monkeypatch):
    monkeypatch.delenv(BO_OPTIMIZER_ENV, raising=False)  # the literals are the default optimizer's
    strategy, budget, fail_ids = case
    run_sweep(tmp_path / "s", _config(tmp_path, strategy, budget, fail_ids), out=None)
    recs = Study.load(tmp_path / "s").records()
    assert [r.generator for r in recs] == [g for _, g in BEFORE[case]]
    for r, (alpha, generator) in zip(recs, BEFORE[case], strict=True):
        if generator == "BoTorch":
            assert r.alpha == pytest.approx(alpha, abs=BOTORCH_ABS), r.trial_id
        else:  # arithmetic only: exactly the same floats
            assert r.alpha == alpha, r.trial_id
    # the request's weights are the two-term case of alpha
    assert all(r.request.reward_weights["wear"] == 0.0 for r in recs)
    assert all(r.weights == (1.0 - r.alpha, r.alpha) for r in recs)


def test_a_study_made_before_objectives_existed_resumes(tmp_path):
    """study.json of a study made before objectives, constraints and grid_points: its config
    has none of them. Resuming it runs the missing trials with the paper's two objectives."""
    config = _config(tmp_path, "extremes", 5)
    run_sweep(tmp_path / "s", config, out=None)
    full = [r.alpha for r in Study.load(tmp_path / "s").records()]
    meta_path = tmp_path / "s" / "study.json"
    meta = json.loads(meta_path.read_text())
    for key in ("objectives", "constraints", "grid_points"):
        meta["config"].pop(key)
        assert key not in meta["identity"]
    meta_path.write_text(json.dumps(meta))
    shutil.rmtree(tmp_path / "s" / "trials" / "0004")
    (tmp_path / "s" / "trials" / "0003" / "result.json").unlink()
    old = Study.load(tmp_path / "s")
    assert old.objective_names == ("tracking_error_deg", "power_w") and old.constraints == ()
    assert old.reference_point == (22.0, 105.6)
    run_sweep(tmp_path / "s", config, out=None)
    recs = Study.load(tmp_path / "s").records()
    assert [r.alpha for r in recs] == full and all(r.completed for r in recs)
