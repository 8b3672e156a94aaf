"""Saved policies as data only: a slot of two files, read without unpickling anything.

A saved policy is a *slot*, a folder (the trial folder for the final
policy, ``checkpoints/<steps>/`` for a checkpoint) holding:

* ``policy.json``: everything but the tensors (:mod:`rl.policy_meta`: the
  network's constructor arguments, spaces, PPO's hyperparameters, the
  ``VecNormalize`` statistics, Adam's parameter groups). Written first.
* ``policy.safetensors``: the policy's state dict (``policy/<key>``: actor,
  critic, ``log_std``) and Adam's state (``optimizer/<param>/<key>``); its
  header names the sha256 of the ``policy.json`` it belongs to. Written
  last, so its sha256 (the result's ``policy_sha256``, what a warm start
  checks) covers the whole slot.

Each file is written atomically. Reading parses the JSON strictly, the
tensors with safetensors, and checks that the two files belong together; a
slot of the old format (SB3's ``policy.zip``, cloudpickled, and
``vecnormalize.pkl``) is refused with :class:`~rl.errors.PickledPolicyError`,
whose line names ``python -m rl convert`` (:mod:`rl.convert`). The model is
rebuilt with SB3's constructor (``PPO("MlpPolicy", ...)``) and
``set_parameters``, as ``PPO.load`` does after unpickling, so a reloaded
policy acts bit for bit as the saved one (``tests/rl/test_policy_io.py``).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from records import atomic_text_file

from .errors import PickledPolicyError, PolicyFileError, PolicyNotFoundError
from .policy_meta import (
    DAMAGED,
    FORMAT,
    PolicyMeta,
    SACPolicyMeta,
    describe,
    first_error,
    meta_model,
    parse_meta,
)

__all__ = [
    "META_FILE",
    "PICKLE_FILES",
    "POLICY_FILE",
    "SavedPolicy",
    "load_policy",
    "read_policy",
    "save_policy_files",
]

POLICY_FILE = "policy.safetensors"
META_FILE = "policy.json"
PICKLE_FILES = ("policy.zip", "vecnormalize.pkl")
"""The old format's files: never loaded (only :mod:`rl.convert` reads them)."""


_UNFIT = (AssertionError, KeyError, RuntimeError, TypeError, ValueError)
"""What SB3's constructor or ``set_parameters`` raises for tensors that do not fit the network."""


def _trial_of(slot: Path) -> Path:
    return slot.parent.parent if slot.parent.name == "checkpoints" else slot


def _check_slot(slot: Path) -> None:
    """Raises PolicyNotFoundError (nothing saved), PickledPolicyError (old format), PolicyFileError."""
    new = [n for n in (META_FILE, POLICY_FILE) if (slot / n).is_file()]
    if len(new) == 2:
        return
    if new:
        missing = META_FILE if new == [POLICY_FILE] else POLICY_FILE
        raise PolicyFileError(slot / missing, f"missing beside {new[0]}: {DAMAGED}")
    old = [n for n in PICKLE_FILES if (slot / n).is_file()]
    if old:
        raise PickledPolicyError(slot, old, _trial_of(slot))
    raise PolicyNotFoundError(slot / POLICY_FILE)


@dataclass(frozen=True)
class SavedPolicy:
    """A slot's policy as read: its description, tensors, and the sha256 of ``policy.safetensors``."""

    slot: Path
    meta: PolicyMeta | SACPolicyMeta
    policy_state: dict[str, Any]
    optimizer_state: dict[str, Any]
    sha256: str

    def parameters(self) -> dict[str, Any]:
        """``{"policy": state dict, "policy.optimizer": Adam state dict}`` (fresh copies) for
        SB3's ``set_parameters``."""
        return {
            "policy": {k: v.clone() for k, v in self.policy_state.items()},
            "policy.optimizer": {
                "state": {
                    i: {k: v.clone() for k, v in s.items()}
                    for i, s in self.optimizer_state["state"].items()
                },
                "param_groups": [dict(g) for g in self.optimizer_state["param_groups"]],
            },
        }

    def _policy_kwargs(self) -> dict[str, Any]:
        """The policy's constructor arguments as SB3 takes them (torch classes, tuples)."""
        import torch

        p = self.meta.policy.model_dump()
        p["activation_fn"] = getattr(torch.nn, p["activation_fn"])
        p["optimizer_kwargs"] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in p["optimizer_kwargs"].items()
        }
        for k in ("features_extractor", "optimizer"):
            del p[k]  # allow-listed to SB3's defaults: FlattenExtractor, Adam
        return p

    def _unfit(self, exc: BaseException) -> PolicyFileError:
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return PolicyFileError(
            self.slot / POLICY_FILE, f"does not fit its {META_FILE}: {why}; {DAMAGED}"
        )

    def build_model(self) -> Any:
        """An SB3 ``PPO`` with this policy's network, weights, Adam state and ``num_timesteps``
        (no env: for prediction, or for ``set_env`` and more training); a SAC policy's ``SAC``.

        Raises:
            PolicyFileError: ``policy.json`` and the tensors do not describe one policy.
        """
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv

        m = self.meta
        if m.algorithm == "SAC":
            return self._build_sac()
        obs, act = m.observation_space.to_box(), m.action_space.to_box()
        p = self._policy_kwargs()
        use_sde = p.pop("use_sde")
        hyper = m.ppo.model_dump()
        steps = hyper.pop("num_timesteps")
        n_envs = hyper.pop("n_envs")
        hyper = {k: v for k, v in hyper.items() if v is not None or k == "target_kl"}
        venv = DummyVecEnv([lambda: _spaces_only(obs, act) for _ in range(n_envs)])
        try:
            model = PPO("MlpPolicy", venv, policy_kwargs=p, use_sde=use_sde, device="cpu", **hyper)
            mine = model.policy.state_dict()
            for k, v in self.policy_state.items():
                if k in mine and (v.shape != mine[k].shape or v.dtype != mine[k].dtype):
                    raise ValueError(
                        f"tensor {k} is {v.dtype} {tuple(v.shape)}, the network's "
                        f"{mine[k].dtype} {tuple(mine[k].shape)}"
                    )
            model.set_parameters(self.parameters(), exact_match=True, device="cpu")
        except _UNFIT as exc:
            raise self._unfit(exc) from None
        venv.close()
        model.env = None
        model.num_timesteps = steps
        if model.use_sde:
            model.policy.reset_noise()
        return model

    def _build_sac(self) -> Any:
        """An SB3 ``SAC`` with this policy's actor and Q-networks and ``num_timesteps`` (a replay
        buffer of one transition: the model is for prediction)."""
        from stable_baselines3 import SAC
        from stable_baselines3.common.vec_env import DummyVecEnv

        m = self.meta
        obs, act = m.observation_space.to_box(), m.action_space.to_box()
        p = self._policy_kwargs()
        hyper = m.sac.model_dump()
        steps, n_envs = hyper.pop("num_timesteps"), hyper.pop("n_envs")
        for k in ("buffer_size", "target_entropy", "ent_coef"):
            hyper.pop(k)
        if hyper["learning_rate"] is None:
            hyper.pop("learning_rate")
        venv = DummyVecEnv([lambda: _spaces_only(obs, act) for _ in range(n_envs)])
        try:
            model = SAC("MlpPolicy", venv, policy_kwargs=p, buffer_size=1, device="cpu", **hyper)
            model.policy.load_state_dict(self.parameters()["policy"], strict=True)
        except _UNFIT as exc:
            raise self._unfit(exc) from None
        finally:
            venv.close()
        model.env = None
        model.num_timesteps = steps
        return model

    def load_normalization(self, vecnorm: Any) -> None:
        """Set ``vecnorm``'s running statistics (``obs_rms``, ``ret_rms``) to the saved ones."""
        n = self.meta.normalization
        if n is not None:
            if n.obs_rms is not None:
                vecnorm.obs_rms = n.obs_rms.build()
            vecnorm.ret_rms = n.ret_rms.build()

    def normalizer(self, env: Any) -> Callable[[np.ndarray], np.ndarray] | None:
        """The frozen ``VecNormalize.normalize_obs`` the policy was trained with, on ``env``
        (a gymnasium env of the policy's spaces); ``None`` without normalization."""
        n = self.meta.normalization
        if n is None:
            return None
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        settings = n.model_dump(exclude={"obs_rms", "ret_rms"})
        vecnorm = VecNormalize(DummyVecEnv([lambda: env]), training=False, **settings)
        self.load_normalization(vecnorm)
        return vecnorm.normalize_obs


def _spaces_only(obs: Any, act: Any) -> Any:
    """A stand-in env with the saved spaces: PPO's constructor reads them, nothing steps it."""
    import gymnasium

    class SpacesOnly(gymnasium.Env):
        def __init__(self) -> None:
            self.observation_space, self.action_space = obs, act

        def step(self, action: Any) -> Any:
            raise RuntimeError("a loaded policy has no environment: call model.set_env first")

        reset = step  # type: ignore[assignment]

    return SpacesOnly()


def read_policy(slot: str | os.PathLike[str], tensors: bytes | None = None) -> SavedPolicy:
    """Read and check the policy saved in ``slot`` (nothing is unpickled).

    Args:
        slot: the folder holding ``policy.json`` and ``policy.safetensors``.
        tensors: the bytes of ``policy.safetensors`` when the caller has read (and hashed) them.

    Raises:
        PolicyNotFoundError: nothing saved there.
        PickledPolicyError: only the old, pickled files are there.
        PolicyFileError: a file is missing, damaged, or does not belong to the other one.
    """
    import safetensors
    import safetensors.torch

    d = Path(slot)
    _check_slot(d)
    tpath, mpath = d / POLICY_FILE, d / META_FILE
    try:
        raw_meta = mpath.read_bytes()
        raw = tensors if tensors is not None else tpath.read_bytes()
    except OSError as exc:
        raise PolicyFileError(exc.filename or d, f"cannot be read: {exc.strerror}") from None
    meta = parse_meta(mpath, raw_meta)
    try:
        loaded = safetensors.torch.load(raw)
        n = int.from_bytes(raw[:8], "little")
        header = json.loads(raw[8 : 8 + n]).get("__metadata__") or {}
    except (safetensors.SafetensorError, ValueError, RuntimeError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise PolicyFileError(tpath, f"not a safetensors file ({why}); {DAMAGED}") from None
    want = hashlib.sha256(raw_meta).hexdigest()
    if header.get("format") != FORMAT or header.get(META_FILE) != want:
        raise PolicyFileError(
            tpath,
            f"was not saved with this {META_FILE} (its header names {header.get(META_FILE)!r}, "
            f"the file's sha256 is {want}); {DAMAGED}",
        )
    policy, state = {}, {}
    try:
        for key, t in loaded.items():
            kind, _, name = key.partition("/")
            if kind == "policy" and name:
                policy[name] = t
                continue
            index, _, entry = name.partition("/")
            if kind != "optimizer" or not index.isdigit() or not entry.isidentifier():
                raise ValueError(f"unexpected tensor {key!r}")
            state.setdefault(int(index), {})[entry] = t
        groups = [dict(g) for g in meta.optimizer.param_groups]
        params = [g.get("params") for g in groups]
        if not all(isinstance(x, list) and all(type(i) is int for i in x) for x in params):
            raise ValueError(f"a parameter group of {META_FILE} has no list of parameter indices")
        if not set(state) <= {i for x in params for i in x}:
            raise ValueError("Adam's state names parameters its parameter groups do not")
    except ValueError as exc:
        raise PolicyFileError(tpath, f"{exc}; {DAMAGED}") from None
    for g in groups:
        g.update({k: tuple(v) for k, v in g.items() if isinstance(v, list) and k != "params"})
    opt = {"state": state, "param_groups": groups}
    return SavedPolicy(d, meta, policy, opt, hashlib.sha256(raw).hexdigest())


def load_policy(
    slot: str | os.PathLike[str], env: Any
) -> tuple[Any, Callable[[np.ndarray], np.ndarray] | None, SavedPolicy]:
    """``(model, normalize_obs or None, saved)`` of the policy in ``slot``, for ``env``.

    Raises:
        PolicyNotFoundError, PickledPolicyError, PolicyFileError: see :func:`read_policy`;
            also when ``env``'s observations have another shape than the policy's.
    """
    saved = read_policy(slot)
    theirs, ours = tuple(saved.meta.observation_space.shape), tuple(env.observation_space.shape)
    if theirs != ours:
        raise PolicyFileError(
            saved.slot / META_FILE, f"observes shape {theirs}, the env gives {ours}"
        )
    return saved.build_model(), saved.normalizer(env), saved


def canonical_safetensors(blob: bytes) -> bytes:
    """``blob`` (a safetensors file) with its JSON header's keys in sorted order.

    safetensors writes the header from a hash map, so the same tensors and metadata come out
    in another key order from one call to the next, and the file's sha256 (a result's
    ``policy_sha256``) with it. The library has no option for a fixed order, so the header is
    rewritten here: the same JSON, keys sorted, padded with spaces to its length (the format's
    own padding), so every tensor's offset is unchanged and any reader reads the same file.
    """
    n = int.from_bytes(blob[:8], "little")
    header = json.loads(blob[8 : 8 + n])
    text = json.dumps(header, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    raw = text.encode("utf-8")
    if len(raw) > n:  # cannot happen for the same JSON written compactly; keep the original
        return blob
    return blob[:8] + raw.ljust(n, b" ") + blob[8 + n :]


def save_policy_files(
    model: Any,
    vecnormalize: Any | None,
    slot: str | os.PathLike[str],
    converted_from: dict[str, Any] | None = None,
) -> dict[str, str]:
    """Save ``model``'s policy, Adam state and ``vecnormalize``'s statistics into ``slot``.

    Each file is written atomically, ``policy.json`` first. Returns the artifacts
    (``{"policy": "policy.safetensors", "policy_meta": "policy.json"}``).

    Raises:
        PolicyFileError: the model is not one this format describes (e.g. another
            activation, optimizer or feature extractor); nothing is written.
    """
    import safetensors.torch

    d = Path(slot)
    data = describe(model, vecnormalize, converted_from)
    try:
        meta_model(data).model_validate(data)
    except ValidationError as exc:
        raise PolicyFileError(
            d / META_FILE, f"cannot describe the model: {first_error(exc)}"
        ) from None
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    tensors = {
        f"policy/{k}": v.detach().cpu().contiguous() for k, v in model.policy.state_dict().items()
    }
    adam = model.policy.optimizer.state_dict()["state"] if data["algorithm"] == "PPO" else {}
    for i, s in adam.items():  # SAC's Adam states are not saved (rl.policy_meta)
        tensors.update({f"optimizer/{i}/{k}": v.detach().cpu().contiguous() for k, v in s.items()})
    header = {"format": FORMAT, META_FILE: hashlib.sha256(text.encode("utf-8")).hexdigest()}
    blob = canonical_safetensors(safetensors.torch.save(tensors, metadata=header))
    with atomic_text_file(d / META_FILE) as f:
        f.write(text)
    with atomic_text_file(d / POLICY_FILE, binary=True) as f:
        f.write(blob)
    return {"policy": POLICY_FILE, "policy_meta": META_FILE}
