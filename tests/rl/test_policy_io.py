"""Saved policies as data only (rl.policy_io, rl.policy_meta): bit-for-bit reloads, strict reads,
and no code run by any file planted in a policy's place.

Expected values: the in-memory model's own actions, normalized observations and Adam state (a
reload must reproduce them exactly); stable-baselines3's own zip reader on a ``policy.zip`` that
SB3 wrote (what the old format held); a planted pickle is shown to run its code when unpickled,
so a missing marker file means the loader did not unpickle it.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from box_env import BoxEnv, box_vec
from rl_helpers import planted, sb3_zip_with

from rl.errors import PickledPolicyError, PolicyFileError, PolicyNotFoundError
from rl.policy_io import read_policy, save_policy_files
from rl.train import load_policy


def _trained(cls_name: str = "PPO", normalize: bool = True):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from rl.numpy_backend import NumpyPPO

    cls = {"PPO": PPO, "NumpyPPO": NumpyPPO}[cls_name]
    vec = box_vec(2, seed=3)
    if normalize:
        vec = VecNormalize(vec, gamma=0.9)
    kwargs = {"net_arch": {"pi": [16, 16], "vf": [16, 16]}, "log_std_init": -0.5}
    if cls is PPO:
        kwargs["optimizer_kwargs"] = {"eps": 1e-5, "fused": True}  # the sb3 backend's fast_update
    model = cls(
        "MlpPolicy",
        vec,
        n_steps=32,
        batch_size=16,
        n_epochs=2,
        seed=1,
        device="cpu",
        policy_kwargs=kwargs,
    )
    model.learn(128)
    return model, vec if normalize else None


def _observations(n: int = 300) -> np.ndarray:
    return np.random.default_rng(7).normal(0.0, 2.0, (n, 4)).astype(np.float32)


def _same_optimizer(a: dict, b: dict) -> bool:
    same_state = a["state"].keys() == b["state"].keys() and all(
        a["state"][i].keys() == b["state"][i].keys()
        and all(torch.equal(a["state"][i][k], b["state"][i][k]) for k in a["state"][i])
        for i in a["state"]
    )
    return same_state and a["param_groups"] == b["param_groups"]


@pytest.mark.parametrize("cls_name", ["PPO", "NumpyPPO"])
def test_a_reloaded_policy_acts_bit_for_bit_as_the_trained_one(tmp_path, cls_name):
    model, vec = _trained(cls_name)
    assert save_policy_files(model, vec, tmp_path) == {
        "policy": "policy.safetensors",
        "policy_meta": "policy.json",
    }
    loaded, normalize = load_policy(tmp_path, BoxEnv())
    obs = _observations()
    vec.training = False
    assert np.array_equal(normalize(obs), vec.normalize_obs(obs))
    x = vec.normalize_obs(obs)
    ours, theirs = model.predict(x, deterministic=True)[0], loaded.predict(x, deterministic=True)[0]
    assert np.array_equal(ours, theirs) and len(np.unique(ours[:, 0])) > 100
    assert _same_optimizer(
        model.policy.optimizer.state_dict(), loaded.policy.optimizer.state_dict()
    )
    assert loaded.num_timesteps == model.num_timesteps == 128
    assert type(loaded.policy.mlp_extractor.policy_net[1]) is torch.nn.Tanh


def test_the_files_hold_what_sb3s_zip_and_pickle_held(tmp_path):
    """The parameters a warm start loads (``set_parameters``) and the statistics it copies are
    the old format's exactly, so it trains exactly as it did from the old files."""
    from stable_baselines3.common.save_util import load_from_zip_file

    model, vec = _trained()
    model.save(tmp_path / "old.zip")
    vec.save(str(tmp_path / "old.pkl"))
    save_policy_files(model, vec, tmp_path)
    _, params, _ = load_from_zip_file(tmp_path / "old.zip", device="cpu")
    new = read_policy(tmp_path).parameters()
    assert params["policy"].keys() == new["policy"].keys()
    assert all(torch.equal(params["policy"][k], new["policy"][k]) for k in new["policy"])
    assert _same_optimizer(params["policy.optimizer"], new["policy.optimizer"])
    with open(tmp_path / "old.pkl", "rb") as f:
        old = pickle.load(f)  # noqa: S301 - the test's own file
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    fresh = VecNormalize(DummyVecEnv([BoxEnv]))
    read_policy(tmp_path).load_normalization(fresh)
    for a, b in ((old.obs_rms, fresh.obs_rms), (old.ret_rms, fresh.ret_rms)):
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.var, b.var)
        assert a.count == b.count


def test_a_policy_without_normalization_has_none(tmp_path):
    model, _ = _trained(normalize=False)
    save_policy_files(model, None, tmp_path)
    assert json.loads((tmp_path / "policy.json").read_text())["normalization"] is None
    loaded, normalize = load_policy(tmp_path, BoxEnv())
    obs = _observations(50)
    assert normalize is None
    det = {"deterministic": True}
    assert np.array_equal(loaded.predict(obs, **det)[0], model.predict(obs, **det)[0])


# -- strict reads -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def saved_slot(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("slot")
    model, vec = _trained()
    save_policy_files(model, vec, d)
    return d


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for name in ("policy.json", "policy.safetensors"):
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


def _edit(meta: dict, path: tuple, value) -> dict:
    node = meta
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return meta


@pytest.mark.parametrize(
    ("path", "value", "named"),
    [
        (("policy", "activation_fn"), "os.system", "policy.activation_fn"),
        (("policy", "features_extractor"), "NatureCNN", "policy.features_extractor"),
        (("optimizer", "name"), "SGD", "optimizer.name"),
        (("policy", "evil"), {"__reduce__": "os.system"}, "policy.evil"),
        (("ppo", "gamma"), "0.99", "ppo.gamma"),
        (("normalization", "obs_rms", "mean"), [0.0], "normalization.obs_rms"),
        (("action_space",), KeyError, "action_space"),
        (("version",), 2, "version"),
    ],
)
def test_policy_json_is_read_strictly(saved_slot, tmp_path, path, value, named):
    d = _copy(saved_slot, tmp_path)
    meta = _edit(json.loads((d / "policy.json").read_text()), path, value)
    (d / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError) as exc:
        read_policy(d)
    msg = str(exc.value)
    assert exc.value.path == d / "policy.json" and named in msg and "\n" not in msg


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ('{"format": "rl-policy", "format": "rl-policy"}', "a key appears twice"),
        ('{"format": NaN}', "NaN is not a JSON number"),
        ('{"format": "rl-po', "not valid JSON"),
        ("", "not valid JSON"),
    ],
)
def test_invalid_or_truncated_policy_json_gives_one_line_naming_it(saved_slot, tmp_path, text, why):
    d = _copy(saved_slot, tmp_path)
    (d / "policy.json").write_text(text)
    with pytest.raises(PolicyFileError, match=why) as exc:
        read_policy(d)
    assert exc.value.path == d / "policy.json" and "\n" not in str(exc.value)
    assert "re-train the trial" in str(exc.value)


@pytest.mark.parametrize("keep", [0, 7, 8, 100, 0.5, -1])
def test_a_truncated_policy_safetensors_gives_one_line_naming_it(saved_slot, tmp_path, keep):
    d = _copy(saved_slot, tmp_path)
    raw = (d / "policy.safetensors").read_bytes()
    n = int(len(raw) * keep) if isinstance(keep, float) else keep
    (d / "policy.safetensors").write_bytes(raw[:n])
    with pytest.raises(PolicyFileError) as exc:
        load_policy(d, BoxEnv())
    assert exc.value.path == d / "policy.safetensors" and "\n" not in str(exc.value)
    assert "not a safetensors file" in str(exc.value) and "re-train the trial" in str(exc.value)


def test_files_of_two_saves_do_not_load_together(saved_slot, tmp_path):
    d = _copy(saved_slot, tmp_path)
    meta = json.loads((d / "policy.json").read_text())
    meta["normalization"]["obs_rms"]["mean"][0] += 1.0  # valid, but not what was saved with it
    (d / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError, match="was not saved with this policy.json") as exc:
        read_policy(d)
    assert exc.value.path == d / "policy.safetensors"


def test_tensors_that_do_not_fit_the_described_network_are_refused(saved_slot, tmp_path):
    from safetensors.torch import load_file, save

    d = _copy(saved_slot, tmp_path)
    tensors = load_file(d / "policy.safetensors")
    tensors["policy/action_net.bias"] = torch.zeros(3)  # the network has 2 actions
    header = {"format": "rl-policy", "policy.json": _sha(d / "policy.json")}
    (d / "policy.safetensors").write_bytes(save(tensors, metadata=header))
    with pytest.raises(PolicyFileError, match="action_net.bias") as exc:
        load_policy(d, BoxEnv())
    assert exc.value.path == d / "policy.safetensors" and "\n" not in str(exc.value)


def _sha(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- planted pickles --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "slot", ["policy.zip", "vecnormalize.pkl", "policy.json", "policy.safetensors"]
)
def test_no_planted_pickle_runs_on_load(saved_slot, tmp_path, slot):
    marker = tmp_path / "marker"
    payload = planted(marker)
    d = tmp_path / "slot"
    if slot in ("policy.json", "policy.safetensors"):
        _copy(saved_slot, d)
        (d / slot).write_bytes(payload)
        expected = PolicyFileError
    else:
        d.mkdir()
        if slot == "policy.zip":
            sb3_zip_with(payload, d / slot)
            from stable_baselines3.common.save_util import load_from_zip_file

            load_from_zip_file(d / slot, device="cpu")  # the control: SB3's reader runs it
            assert marker.exists()
            marker.unlink()
        else:
            (d / slot).write_bytes(payload)
        expected = PickledPolicyError
    with pytest.raises(expected) as exc:
        load_policy(d, BoxEnv())
    assert not marker.exists()
    msg = str(exc.value)
    assert "\n" not in msg and str(d) in msg
    if expected is PickledPolicyError:
        assert f"python -m rl convert {d}" in msg and slot in msg


def test_stray_pickles_beside_the_files_are_never_read(saved_slot, tmp_path):
    marker = tmp_path / "marker"
    payload = planted(marker)
    d = _copy(saved_slot, tmp_path / "slot")
    (d / "vecnormalize.pkl").write_bytes(payload)
    sb3_zip_with(payload, d / "policy.zip")
    model, normalize = load_policy(d, BoxEnv())
    assert normalize is not None and not marker.exists()


def test_a_checkpoint_of_the_old_format_names_its_trial_in_the_convert_line(tmp_path):
    slot = tmp_path / "trial" / "checkpoints" / "0000000128"
    slot.mkdir(parents=True)
    (slot / "policy.zip").write_bytes(b"PK")
    with pytest.raises(PickledPolicyError) as exc:
        read_policy(slot)
    assert exc.value.trial_dir == tmp_path / "trial"
    assert f"python -m rl convert {tmp_path / 'trial'}`" in str(exc.value)


def test_missing_files_are_named(saved_slot, tmp_path):
    with pytest.raises(PolicyNotFoundError):
        read_policy(tmp_path)
    d = _copy(saved_slot, tmp_path / "half")
    (d / "policy.safetensors").unlink()
    with pytest.raises(PolicyFileError, match="missing beside policy.json") as exc:
        read_policy(d)
    assert exc.value.path == d / "policy.safetensors"


def test_a_model_the_format_cannot_describe_is_refused_before_writing(tmp_path):
    from stable_baselines3 import PPO

    model = PPO(
        "MlpPolicy",
        box_vec(1),
        n_steps=16,
        batch_size=16,
        device="cpu",
        policy_kwargs={"activation_fn": torch.nn.Hardtanh},
    )
    with pytest.raises(PolicyFileError, match="policy.activation_fn"):
        save_policy_files(model, None, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_saving_the_same_model_again_writes_the_same_bytes(tmp_path):
    """safetensors writes its header from a hash map (key order varies per call); the saved
    file is canonical, so its sha256 (``policy_sha256``) is a function of the model alone, and
    safetensors' own reader reads the same tensors and metadata from it."""
    import hashlib

    import safetensors
    import safetensors.torch

    model, vec = _trained("NumpyPPO")
    digests = set()
    for i in range(6):
        save_policy_files(model, vec, tmp_path / str(i))
        digests.add(
            hashlib.sha256((tmp_path / str(i) / "policy.safetensors").read_bytes()).hexdigest()
        )
    assert len(digests) == 1
    path = tmp_path / "0" / "policy.safetensors"
    tensors = safetensors.torch.load_file(path)
    expected = model.policy.state_dict()
    assert all(torch.equal(tensors[f"policy/{k}"], v) for k, v in expected.items())
    with safetensors.safe_open(path, "pt") as f:
        meta = f.metadata()
    assert meta["format"] and len(meta["policy.json"]) == 64
    n = int.from_bytes(path.read_bytes()[:8], "little")
    header = json.loads(path.read_bytes()[8 : 8 + n])
    assert list(header) == sorted(header)
    assert list(header["__metadata__"]) == sorted(header["__metadata__"])
