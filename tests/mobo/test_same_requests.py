"""studies/same_requests.py: a changed config checked against finished fake studies."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from mobo_helpers import FAKE_TRIAL, load_benchmark

from mobo.config import StudyConfig
from mobo.sweep import run_sweep


@pytest.fixture(scope="module")
def same():
    return load_benchmark("same_requests")


def _toml(path: Path, fmu: Path, budget: int, extra: str = "", spin: bool = False) -> Path:
    """A conditioned study config running the fake trial (its train table as the fake needs)."""
    path.write_text(
        f'strategy = "conditioned"\nbudget = {budget}\nfmu = "{fmu}"\n'
        f"trial_command = {json.dumps([sys.executable, str(FAKE_TRIAL), '{trial_dir}'])}\n"
        f"reference_point = [60.0, 105.6]\nfinetune_timesteps = 100\n{extra}"
        "[train]\ntotal_timesteps = 1000\n"
        + ('[train.fake]\nspin_ids = ["0000"]\n' if spin else "")
        + '[conditioning]\neval_alphas = "0:1:0.5"\n'
    )
    return path


def test_a_restart_config_asks_what_a_plain_study_did_unless_its_rule_fires(
    same, dummy_fmu, tmp_path
):
    restart = "restarts = 1\nfinetunes = 1\n"
    for spin in (False, True):
        plain = _toml(tmp_path / f"plain{spin}.toml", dummy_fmu, 2, spin=spin)
        run_sweep(tmp_path / f"s{spin}", StudyConfig.from_toml(plain), out=None)
    cfg = _toml(tmp_path / "restart.toml", dummy_fmu, 3, restart)
    # the fake's spin only exists in the train table: a config without it asks other trains
    cfg_spin = _toml(tmp_path / "restart-spin.toml", dummy_fmu, 3, restart, spin=True)
    assert same.check(cfg, tmp_path / "sFalse") == (True, "2 trials, the same requests")
    ok, what = same.check(cfg_spin, tmp_path / "sTrue")  # the first never tracks: a restart
    assert not ok and what == "trial 0001 differs in conditioning, env, parent, seed, train"
    ok, what = same.check(_toml(tmp_path / "more.toml", dummy_fmu, 3), tmp_path / "sFalse")
    assert not ok and what == "the config would go on after trial 0001"
