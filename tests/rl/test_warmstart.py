"""Warm starts: a trial starts from its parent's weights, keeps the lineage, refuses a parent that does not fit.

Expected values: the parent's saved tensors read back with safetensors itself
(``safetensors.torch.load_file``), compared with the child's before its first
update; a cold start from the same seed shows the comparison can fail.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from records import TrainConfig, read_request, read_result, sha256_file
from rl.trial import build_env_config, run_trial
from rl.trial_plan import plan_trial


def _parent_ref(d: Path, **kw) -> dict:
    return {"trial": str(d), "policy_sha256": sha256_file(d / "policy.safetensors"), **kw}


@pytest.fixture
def one_alpha_parent(make_trial) -> Path:
    d = make_trial(alpha=0.0, seed=4)
    assert run_trial(d).status == "completed"
    return d


@pytest.fixture
def conditioned_parent(make_trial) -> Path:
    d = make_trial(alpha=0.0, seed=5, conditioning={"eval_alphas": [0.0, 1.0]})
    assert run_trial(d).status == "completed"
    return d


class _Capture:
    """SB3 callback: the policy's parameters when training starts and at the first rollout."""

    def __new__(cls):
        from stable_baselines3.common.callbacks import BaseCallback

        class Capture(BaseCallback):
            def __init__(self):
                super().__init__()
                self.at_start = None
                self.engine_at_first_rollout = None
                self.optimizer_at_start = None

            def _on_training_start(self):
                p = self.model.policy
                self.at_start = torch.nn.utils.parameters_to_vector(p.parameters()).detach().clone()
                self.optimizer_at_start = {
                    k: v.clone() for k, v in p.optimizer.state[p.log_std].items()
                }

            def _on_rollout_start(self):
                eng = getattr(self.model, "_np_engine", None)
                if eng is not None and self.engine_at_first_rollout is None:
                    self.engine_at_first_rollout = eng.to_torch_order(eng.flat).copy()

            def _on_step(self):
                return True

        return Capture()


def _train_child(d: Path, parent: Path | None, **train) -> tuple:
    from rl.train import train_policy

    req = read_request(d)
    cfg = TrainConfig.from_dict({**req.train, **train})
    plan = plan_trial(req, d, cfg, build_env_config(req))
    if parent is None:
        plan = type(plan)(env_config=plan.env_config)
    cap = _Capture()
    out = train_policy(
        cfg,
        plan.env_config,
        req.seed,
        d,
        lambda: None,
        parent=plan.parent,
        extra_callbacks=[cap],
    )
    return cap, out


@pytest.mark.parametrize("backend", ["numpy", "sb3"])
def test_a_warm_start_really_starts_from_the_parents_weights(make_trial, one_alpha_parent, backend):
    from safetensors.torch import load_file

    saved = load_file(one_alpha_parent / "policy.safetensors")
    child = make_trial(alpha=0.7, seed=9, parent=_parent_ref(one_alpha_parent))
    cap, out = _train_child(child, one_alpha_parent, backend=backend)
    names = [n for n, _ in out.model.policy.named_parameters()]  # the optimizer's order
    theirs = torch.cat([saved[f"policy/{n}"].flatten() for n in names])
    assert torch.equal(cap.at_start, theirs)
    adam = saved[f"optimizer/{names.index('log_std')}/exp_avg"]
    assert torch.equal(cap.optimizer_at_start["exp_avg"], adam) and adam.abs().max() > 0
    if backend == "numpy":  # the numpy engine acts with the parent's weights too
        assert np.array_equal(cap.engine_at_first_rollout, theirs.numpy())
    after = torch.nn.utils.parameters_to_vector(out.model.policy.parameters()).detach()
    assert not torch.equal(after, theirs)  # and then it trains
    # a cold start from the same request would not have those weights
    cold = make_trial(alpha=0.7, seed=9)
    cap_cold, _ = _train_child(cold, None, backend=backend)
    assert not torch.equal(cap_cold.at_start, theirs)


def test_warm_started_trial_keeps_the_lineage(make_trial, one_alpha_parent):
    p = read_result(one_alpha_parent)
    child = make_trial(alpha=0.6, seed=1, parent=_parent_ref(one_alpha_parent))
    r = run_trial(child)
    assert r.status == "completed", r.error
    lin = r.parent
    assert (lin.trial_id, lin.alpha, lin.seed, lin.conditioned) == (p.trial_id, 0.0, 4, False)
    assert lin.policy_sha256 == p.policy_sha256 and lin.trial == str(one_alpha_parent)
    assert lin.training_steps == p.training_steps == 256 and lin.total_training_steps == 256
    assert r.training_steps == 256 and r.total_training_steps == 512
    # a grandchild, by a path relative to its own folder
    rel = Path("..") / child.name
    grand = make_trial(alpha=0.65, parent=_parent_ref(child, trial=str(rel)))
    g = run_trial(grand)
    assert g.status == "completed", g.error
    assert g.parent.trial_id == r.trial_id and g.parent.parent == lin
    assert g.parent.total_training_steps == 512 and g.total_training_steps == 768


def test_a_conditioned_parent_is_fine_tuned_at_one_alpha(make_trial, conditioned_parent):
    p = read_result(conditioned_parent)
    child = make_trial(
        alpha=0.2, env={"observe_alpha": True}, parent=_parent_ref(conditioned_parent)
    )
    r = run_trial(child)
    assert r.status == "completed", r.error
    assert r.parent.conditioned is True and r.parent.policy_sha256 == p.policy_sha256
    assert r.env_config["observe_alpha"] is True and r.conditioning is None


def test_a_checkpoint_can_be_the_parent(make_trial):
    parent = make_trial(conditioning={"eval_alphas": [0.0], "checkpoint_every": 128})
    assert run_trial(parent).status == "completed"
    ck = "checkpoints/0000000128/policy.safetensors"
    ref = {"trial": str(parent), "policy": ck, "policy_sha256": sha256_file(parent / ck)}
    r = run_trial(make_trial(alpha=0.1, env={"observe_alpha": True}, parent=ref))
    assert r.status == "completed", r.error
    assert r.parent.policy == ck and r.parent.training_steps == 128
    assert r.total_training_steps == 256 + 128


def _failed(r):
    assert r.status == "failed" and r.error.type == "ParentPolicyError", r.error
    assert r.training_steps == 0
    return r.error.message


def test_a_parent_whose_sha256_differs_fails_the_trial(make_trial, one_alpha_parent):
    ref = _parent_ref(one_alpha_parent, policy_sha256="0" * 64)
    msg = _failed(run_trial(make_trial(parent=ref)))
    assert "0" * 64 in msg and sha256_file(one_alpha_parent / "policy.safetensors") in msg


def test_a_missing_parent_fails_the_trial(make_trial, tmp_path):
    ref = {"trial": str(tmp_path / "nowhere"), "policy_sha256": "1" * 64}
    assert "no such file" in _failed(run_trial(make_trial(parent=ref)))


def test_an_observation_layout_mismatch_fails_the_trial(
    make_trial, one_alpha_parent, conditioned_parent
):
    # a one-alpha parent (3 entries) under a conditioned child (4)
    msg = _failed(run_trial(make_trial(conditioning={}, parent=_parent_ref(one_alpha_parent))))
    assert "(3,)" in msg and "(4,)" in msg and "observe_alpha" in msg
    # a conditioned parent under a child that does not observe alpha
    msg = _failed(run_trial(make_trial(parent=_parent_ref(conditioned_parent))))
    assert "(4,)" in msg and "(3,)" in msg


def test_a_parent_that_observed_the_pitch_otherwise_fails_the_trial(make_trial, conditioned_parent):
    # the same shape, another layout: a conditioned parent that saw the clipped pitch and
    # alpha (4 entries) under a one-alpha child that sees the pitch's sine and cosine (4)
    ref = _parent_ref(conditioned_parent)
    child = make_trial(env={"pitch_observation": "sincos"}, parent=ref)
    msg = _failed(run_trial(child))
    assert "'clipped'" in msg and "'sincos'" in msg and "env.pitch_observation" in msg
    from rl.errors import ParentPolicyError
    from rl.warmstart import resolve_parent

    req = read_request(child)
    with pytest.raises(ParentPolicyError) as exc:
        resolve_parent(req.parent, child, TrainConfig(), pitch_observation="sincos")
    assert (exc.value.problem, exc.value.expected, exc.value.actual) == (
        "observation",
        "sincos",
        "clipped",
    )


def test_a_different_network_fails_the_trial(make_trial, one_alpha_parent, tiny_train):
    train = {**tiny_train, "net_arch": [32, 32]}
    msg = _failed(run_trial(make_trial(train=train, parent=_parent_ref(one_alpha_parent))))
    assert "[64, 64]" in msg and "[32, 32]" in msg


def test_parent_errors_carry_the_problem_and_both_values(make_trial, one_alpha_parent):
    from rl.errors import ParentPolicyError
    from rl.warmstart import resolve_parent

    req = read_request(make_trial(parent=_parent_ref(one_alpha_parent, policy_sha256="f" * 64)))
    with pytest.raises(ParentPolicyError) as exc:
        resolve_parent(req.parent, one_alpha_parent.parent, TrainConfig())
    assert exc.value.problem == "sha256" and exc.value.expected == "f" * 64
    assert exc.value.actual == sha256_file(one_alpha_parent / "policy.safetensors")
    ok = read_request(make_trial(parent=_parent_ref(one_alpha_parent)))
    with pytest.raises(ParentPolicyError) as exc:
        resolve_parent(ok.parent, one_alpha_parent.parent, TrainConfig(net_arch=(8,)))
    assert (exc.value.problem, exc.value.expected, exc.value.actual) == ("network", [8], [64, 64])
    with pytest.raises(ParentPolicyError) as exc:
        resolve_parent(ok.parent, one_alpha_parent.parent, TrainConfig(normalize=True))
    assert exc.value.problem == "normalize"
    # the parent saw no extra entries and acted directly
    with pytest.raises(ParentPolicyError) as exc:
        resolve_parent(
            ok.parent, one_alpha_parent.parent, TrainConfig(), observe_extra=("prev_action",)
        )
    assert (exc.value.problem, exc.value.expected, exc.value.actual) == (
        "observation",
        ["prev_action"],
        [],
    )
    assert "env.observe_extra" in str(exc.value)
    with pytest.raises(ParentPolicyError) as exc:
        resolve_parent(
            ok.parent, one_alpha_parent.parent, TrainConfig(), action_mode="residual_pid"
        )
    assert (exc.value.problem, exc.value.expected, exc.value.actual) == (
        "action",
        "residual_pid",
        "direct",
    )
    resolve_parent(ok.parent, one_alpha_parent.parent, TrainConfig())  # the same layout fits


def _box_ppo(cls_name: str, seed: int, load=None):
    """A PPO (stock or numpy) on the box env with VecNormalize; ``load(vecnorm, model)`` runs
    where :func:`rl.train.train_policy` loads a parent (statistics, then parameters)."""
    from box_env import box_vec
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from rl.numpy_backend import NumpyPPO

    vec = VecNormalize(box_vec(2, seed=seed), gamma=0.9)
    cls = {"PPO": PPO, "NumpyPPO": NumpyPPO}[cls_name]
    make = lambda: cls(  # noqa: E731
        "MlpPolicy",
        vec,
        n_steps=32,
        batch_size=16,
        n_epochs=2,
        seed=seed,
        device="cpu",
        policy_kwargs={"net_arch": {"pi": [16, 16], "vf": [16, 16]}},
    )
    if load is None:
        model = make()
    else:
        load(vec, None)
        model = make()
        load(None, model)
    model.learn(128)
    return model, vec


@pytest.mark.parametrize("cls_name", ["PPO", "NumpyPPO"])
def test_a_warm_start_from_the_files_trains_as_one_from_the_old_pickles(tmp_path, cls_name):
    """The old loader (SB3's zip reader and pickle, as rl.warmstart was) against ParentPolicy on
    the same parent saved both ways: the children's weights, Adam state and statistics after
    training are equal to the bit."""
    import pickle

    from stable_baselines3.common.save_util import load_from_zip_file

    from records import Lineage
    from rl.policy_io import read_policy, save_policy_files
    from rl.warmstart import ParentPolicy

    parent, pvec = _box_ppo(cls_name, 1)
    parent.save(tmp_path / "policy.zip")
    pvec.save(str(tmp_path / "vecnormalize.pkl"))
    slot = tmp_path / "new"
    save_policy_files(parent, pvec, slot)

    def old(vec, model):
        if vec is not None:
            with open(tmp_path / "vecnormalize.pkl", "rb") as f:
                saved = pickle.load(f)  # noqa: S301 - the test's own file
            vec.obs_rms, vec.ret_rms = saved.obs_rms, saved.ret_rms
        if model is not None:
            _, params, _ = load_from_zip_file(tmp_path / "policy.zip", device="cpu")
            model.set_parameters(params, exact_match=True, device="cpu")

    lineage = Lineage(
        trial=str(slot),
        trial_id="p",
        policy="policy.safetensors",
        policy_sha256="0" * 64,
        alpha=0.0,
        seed=1,
        conditioned=False,
        training_steps=128,
        total_training_steps=128,
    )
    pp = ParentPolicy(slot / "policy.safetensors", read_policy(slot), lineage, False)

    def new(vec, model):
        if vec is not None:
            pp.load_normalization(vec)
        if model is not None:
            pp.load_into(model)

    (a, va), (b, vb) = _box_ppo(cls_name, 5, old), _box_ppo(cls_name, 5, new)
    cold, _ = _box_ppo(cls_name, 5)
    vec_of = torch.nn.utils.parameters_to_vector
    pa, pb = vec_of(a.policy.parameters()).detach(), vec_of(b.policy.parameters()).detach()
    assert torch.equal(pa, pb) and not torch.equal(pa, vec_of(cold.policy.parameters()).detach())
    sa, sb = a.policy.optimizer.state_dict()["state"], b.policy.optimizer.state_dict()["state"]
    assert all(torch.equal(sa[i][k], sb[i][k]) for i in sa for k in sa[i])
    for x, y in ((va.obs_rms, vb.obs_rms), (va.ret_rms, vb.ret_rms)):
        assert np.array_equal(x.mean, y.mean) and np.array_equal(x.var, y.var)
        assert x.count == y.count
