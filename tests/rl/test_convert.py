"""``python -m rl convert``: an old, pickled trial folder rewritten as data only, evaluating as before.

The old folder is made as the old code made it: SB3's ``model.save`` (``policy.zip``) and
``VecNormalize.save`` (``vecnormalize.pkl``) of the trained model, for the final policy and the
checkpoint. Expected values: the tensors and statistics of the trial's own save, and the
objectives its record holds (a re-evaluation of the converted policy must reproduce them exactly).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from rl_helpers import rl_command

from records import TrialRequest, read_result, sha256_file, write_request
from rl.trial import run_trial

SLOTS = (".", "checkpoints/0000000128")


def _spaces_env(obs, act):
    import gymnasium

    class Spaces(gymnasium.Env):
        def __init__(self):
            self.observation_space, self.action_space = obs, act

    return Spaces()


def _to_old_format(slot: Path) -> None:
    """Replace the slot's files with the pickled ones the old code wrote for the same policy."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from rl.policy_io import read_policy

    saved = read_policy(slot)
    model = saved.build_model()
    model.save(slot / "policy.zip")
    venv = DummyVecEnv([lambda: _spaces_env(model.observation_space, model.action_space)])
    settings = saved.meta.normalization.model_dump(exclude={"obs_rms", "ret_rms"})
    vec = VecNormalize(venv, **settings)
    saved.load_normalization(vec)
    vec.save(str(slot / "vecnormalize.pkl"))
    (slot / "policy.json").unlink()
    (slot / "policy.safetensors").unlink()


@pytest.fixture(scope="module")
def new_trial(tmp_path_factory, twin_fmu, tiny_train_shared) -> Path:
    """A tiny conditioned trial with normalization and a checkpoint, saved as data only."""
    d = tmp_path_factory.mktemp("convert") / "t0"
    req = TrialRequest(
        trial_id="t0",
        alpha=0.5,
        seed=3,
        fmu=str(twin_fmu),
        train={**tiny_train_shared, "normalize": True},
        conditioning={"eval_alphas": [0.0, 1.0], "checkpoint_every": 128},
    )
    write_request(d, req)
    assert run_trial(d).status == "completed"
    return d


@pytest.fixture
def old_trial(new_trial, tmp_path) -> Path:
    d = tmp_path / "old"
    shutil.copytree(new_trial, d)
    for s in SLOTS:
        _to_old_format(d / s)
    return d


def _tensors(slot: Path) -> dict[str, torch.Tensor]:
    from safetensors.torch import load_file

    return load_file(slot / "policy.safetensors")


def test_convert_rewrites_every_slot_and_the_policy_evaluates_as_recorded(new_trial, old_trial):
    from rl.reevaluate import evaluate_trial

    zips = {s: sha256_file(old_trial / s / "policy.zip") for s in SLOTS}
    p = rl_command("convert", str(old_trial))
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 0, out
    assert json.loads(out.splitlines()[-1])["converted"] == [str(old_trial / s) for s in SLOTS]
    for s in SLOTS:
        slot, orig = old_trial / s, new_trial / s
        assert not (slot / "policy.zip").exists() and not (slot / "vecnormalize.pkl").exists()
        ours, theirs = _tensors(slot), _tensors(orig)
        assert ours.keys() == theirs.keys() and all(torch.equal(ours[k], theirs[k]) for k in ours)
        meta, orig_meta = (json.loads((x / "policy.json").read_text()) for x in (slot, orig))
        assert meta["normalization"] == orig_meta["normalization"]
        assert meta["converted_from"]["policy_zip"] == zips[s]
    entry = evaluate_trial(old_trial, label="converted")
    assert entry["objectives"] == read_result(new_trial).objectives.model_dump()


def test_convert_keeps_the_pickles_when_asked_and_leaves_converted_slots_alone(old_trial):
    from rl.convert import convert_trial

    assert convert_trial(old_trial, keep=True) == [old_trial / s for s in SLOTS]
    assert (old_trial / "policy.zip").is_file() and (old_trial / "vecnormalize.pkl").is_file()
    before = sha256_file(old_trial / "policy.safetensors")
    assert convert_trial(old_trial) == []  # already converted
    assert sha256_file(old_trial / "policy.safetensors") == before


def test_an_unreadable_pickle_gives_one_line(tmp_path):
    (tmp_path / "policy.zip").write_bytes(b"PK\x03\x04 truncated")
    p = rl_command("convert", str(tmp_path))
    out, _ = p.communicate(timeout=120)
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert p.returncode == 1 and len(lines) == 1, out
    assert "PolicyFileError" in lines[0] and str(tmp_path / "policy.zip") in lines[0]
    assert not (tmp_path / "policy.json").exists()


def test_a_request_naming_policy_zip_resolves_once_the_parent_is_converted(
    old_trial, make_trial, tiny_train
):
    from rl.convert import convert_trial

    ck = "checkpoints/0000000128/policy.zip"
    ref = {"trial": str(old_trial), "policy": ck, "policy_sha256": sha256_file(old_trial / ck)}
    child = dict(alpha=0.2, env={"observe_alpha": True}, parent=ref)
    child_train = {**tiny_train, "normalize": True, "total_timesteps": 128}
    r = run_trial(make_trial(train=child_train, **child))
    assert r.status == "failed" and r.error.type == "ParentPolicyError"
    assert "python -m rl convert" in r.error.message and "\n" not in r.error.message
    convert_trial(old_trial)
    r = run_trial(make_trial(train=child_train, **child))
    assert r.status == "completed", r.error
    assert r.parent.policy == ck and r.parent.policy_sha256 == ref["policy_sha256"]
    assert r.parent.training_steps == 128
    other = {**ref, "policy_sha256": "0" * 64}
    r = run_trial(make_trial(train=child_train, **{**child, "parent": other}))
    assert r.status == "failed" and "0" * 64 in r.error.message
    assert ref["policy_sha256"] in r.error.message


def test_a_converted_checkpoint_evaluates_like_the_original(new_trial, old_trial):
    from rl.convert import convert_trial
    from rl.front import evaluate_front

    convert_trial(old_trial)
    a = evaluate_front(
        new_trial, "0:1:0.5", label="ck_new", policy=f"{SLOTS[1]}/policy.safetensors", test=False
    )
    b = evaluate_front(
        old_trial, "0:1:0.5", label="ck_old", policy=f"{SLOTS[1]}/policy.zip", test=False
    )
    assert b.front.policy == f"{SLOTS[1]}/policy.safetensors"
    assert [p.objectives for p in a.front.points] == [p.objectives for p in b.front.points]
    assert np.isfinite([p.objectives.power_w for p in b.front.points]).all()
