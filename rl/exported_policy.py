"""What an exported controller computes (:class:`ExportedPolicy`), and its ONNX graph.

Both export formats (:mod:`rl.export`) hold the same function, from the raw observation vector (the
env's, :func:`twin.env.observation_layout`) to the voltage ``u`` [V] the env
would command:

1. normalization, where the trial trained with ``VecNormalize``:
   ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)`` with the
   saved statistics (``sqrt(var + epsilon)`` is stored, computed as
   ``VecNormalize`` computes it);
2. rounded to float32, as SB3 feeds the network (``VecNormalize.normalize_obs`` returns
   float32, the env's observations are float32, ``predict`` casts to float32);
3. the actor MLP and the action head (``mlp_extractor.policy_net``,
   ``action_net``: the Gaussian's mean, the deterministic action);
4. ``a = clip(mean, low, high)`` (the action space, [-1, 1]) and
   ``u = U_MAX_V a`` (24 V), as the env scales it.

Everything else is float64: the weights are the saved float32 values,
exactly; each operation rounds once. ``model.predict`` computes the network in
float32, so the two differ by float32 rounding (a few 1e-7 of the action,
``tests/rl/test_export.py`` measures it); against the same network evaluated
in float64 by torch the export agrees to 1e-12 V. A safety layer of the
trial's env (rate or current limit) is not part of the controller: it sits
between the controller and the plant, and the exported metadata says so.

This module reads the policy (:func:`read_exported_policy`) and writes ONNX
(:func:`onnx_model`, needs the ``export`` extra: ``onnx``); :mod:`rl.export_fmu`
writes the FMU.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import RLError

__all__ = [
    "ACTIVATIONS",
    "OPSET",
    "ExportError",
    "ExportedPolicy",
    "onnx_model",
    "read_exported_policy",
    "write_onnx",
]

#: The ONNX opset the graph is written for (and IR version 8, what opset 17 came with).
OPSET = 17
_IR_VERSION = 8
#: The activations an export can state, each in ONNX and in C (GELU needs ``erf``, which
#: onnxruntime has for float32 only).
ACTIVATIONS = ("Tanh", "ReLU", "LeakyReLU", "ELU", "SiLU")
_LEAKY_SLOPE = 0.01  # torch.nn.LeakyReLU's default, the one SB3 builds
_LAYER = re.compile(r"^mlp_extractor\.policy_net\.(\d+)\.weight$")


class ExportError(RLError, ValueError):
    """The policy cannot be exported as asked (``reason`` says why and what to do)."""

    def __init__(self, what: str | Path, reason: str):
        self.what = str(what)
        self.reason = reason
        super().__init__(f"{self.what}: {reason}")


@dataclass(frozen=True)
class ExportedPolicy:
    """What an exported controller computes, as float64 arrays (see the module docstring)."""

    trial_id: str
    policy_file: str
    """The ``policy.safetensors`` exported, relative to the trial folder."""
    policy_sha256: str
    observations: tuple[tuple[str, str], ...]
    """``(name, definition)`` of each observation entry, in order."""
    activation: str
    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    """``(W, b)`` of each actor layer then of the action head; ``W`` is ``(out, in)``."""
    obs_mean: np.ndarray | None
    obs_std: np.ndarray | None
    """``sqrt(var + epsilon)`` of ``VecNormalize`` (``None``: the trial did not normalize)."""
    clip_obs: float | None
    action_low: float
    action_high: float
    u_max_v: float
    alpha: float
    """The trial's alpha (a conditioned policy's FMU starts its ``alpha`` parameter there)."""
    wear_weight: float
    omega_max: float
    """The env's pitch-rate scale [rad/s] (``pitch_rate = omega / omega_max``, clipped)."""
    safety_layer: dict[str, float] | None = None
    """The trial env's safety-layer limits (not part of the controller), or ``None``."""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_obs(self) -> int:
        return len(self.observations)

    @property
    def observation_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.observations)

    def metadata(self) -> dict[str, str]:
        """The key/value metadata both formats carry (values are strings; lists as JSON)."""
        norm = (
            "none"
            if self.obs_mean is None
            else f"VecNormalize: clip((obs - mean) / sqrt(var + epsilon), +-{self.clip_obs!r})"
        )
        safety = (
            "none"
            if self.safety_layer is None
            else "not included; the trial's env limits the voltage after the controller: "
            + json.dumps(self.safety_layer)
        )
        return {
            "trial_id": self.trial_id,
            "policy_file": self.policy_file,
            "policy_sha256": self.policy_sha256,
            "observation_names": json.dumps(list(self.observation_names)),
            "observation_definitions": json.dumps([d for _, d in self.observations]),
            "observation_unit": "1",
            "omega_max_rad_s": repr(self.omega_max),
            "output": "u",
            "output_unit": "V",
            "output_definition": f"u = {self.u_max_v!r} * clip(action, {self.action_low!r}, "
            f"{self.action_high!r}), the deterministic action (the Gaussian's mean)",
            "normalization": norm,
            "activation": self.activation,
            "hidden_layers": json.dumps([int(w.shape[0]) for w, _ in self.layers[:-1]]),
            "safety_layer": safety,
            "precision": "float64, the network's input rounded to float32 (as SB3 feeds it)",
        }


def _slot(trial: Path, policy: str | None) -> tuple[Path, str]:
    from .policy_io import POLICY_FILE

    rel = Path(policy) if policy is not None else Path(POLICY_FILE)
    path = (trial / rel).resolve()
    if path.name != POLICY_FILE or not path.is_relative_to(trial.resolve()):
        raise ExportError(
            "--policy", f"must be a {POLICY_FILE} inside the trial folder, got {policy!r}"
        )
    return path.parent, path.relative_to(trial.resolve()).as_posix()


def read_exported_policy(
    trial_dir: str | os.PathLike[str], policy: str | None = None
) -> ExportedPolicy:
    """The controller of a trial's saved policy (``policy``: a checkpoint's file, relative to
    the trial folder, e.g. ``checkpoints/0000000128/policy.safetensors``).

    Raises:
        RecordError: the request is missing or invalid.
        PolicyNotFoundError, PolicyFileError: see :func:`rl.policy_io.read_policy`.
        ExportError: a policy this export cannot state (activation, squashed or
            multi-dimensional action, an observation of another shape than the env's).
    """
    from records import read_request
    from twin.env import observation_layout
    from twin.env_config import U_MAX_V

    from .policy_io import read_policy
    from .trial_config import build_env_config, training_env_config

    d = Path(trial_dir)
    request = read_request(d)
    env_cfg = training_env_config(request, build_env_config(request))
    slot, rel = _slot(d, policy)
    saved = read_policy(slot)
    meta = saved.meta
    where = slot / "policy.json"
    if meta.algorithm != "PPO":
        raise ExportError(where, f"a {meta.algorithm} policy: only PPO policies are exported")
    layout = observation_layout(env_cfg)
    if tuple(meta.observation_space.shape) != (len(layout),):
        raise ExportError(
            where,
            f"observes shape {tuple(meta.observation_space.shape)}, the trial's env "
            f"{len(layout)} entries ({', '.join(n for n, _ in layout)})",
        )
    if tuple(meta.action_space.shape) != (1,):
        raise ExportError(where, f"acts with shape {tuple(meta.action_space.shape)}, not (1,)")
    act = meta.policy.activation_fn
    if act not in ACTIVATIONS:
        raise ExportError(
            where, f"activation {act} cannot be exported (only {', '.join(ACTIVATIONS)})"
        )
    if meta.policy.squash_output:
        raise ExportError(where, "a policy with squash_output cannot be exported")
    state = saved.policy_state
    index = sorted(int(m.group(1)) for k in state if (m := _LAYER.match(k)))
    names = [f"mlp_extractor.policy_net.{i}" for i in index] + ["action_net"]
    layers = []
    width = len(layout)
    for name in names:
        try:
            w = state[f"{name}.weight"].detach().double().numpy().copy()
            b = state[f"{name}.bias"].detach().double().numpy().copy()
        except KeyError as exc:
            raise ExportError(where, f"the policy has no tensor {exc.args[0]}") from None
        if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
            raise ExportError(where, f"{name} has shape {tuple(w.shape)}, expected (*, {width})")
        width = w.shape[0]
        layers.append((w, b))
    if width != 1:
        raise ExportError(where, f"the action head has {width} outputs, not 1")
    mean = std = clip = None
    n = meta.normalization
    if n is not None and n.norm_obs and n.obs_rms is not None:
        mean = np.asarray(n.obs_rms.mean, np.float64).reshape(-1)
        std = np.sqrt(np.asarray(n.obs_rms.var, np.float64).reshape(-1) + n.epsilon)
        clip = float(n.clip_obs)
    low = float(np.float32(meta.action_space.low[0]))
    high = float(np.float32(meta.action_space.high[0]))
    safety = {
        k: float(v)
        for k, v in (
            ("voltage_rate_limit_v_per_s", env_cfg.voltage_rate_limit_v_per_s),
            ("current_limit_a", env_cfg.current_limit_a),
        )
        if v is not None
    }
    return ExportedPolicy(
        trial_id=request.trial_id,
        policy_file=rel,
        policy_sha256=saved.sha256,
        observations=layout,
        activation=act,
        layers=tuple(layers),
        obs_mean=mean,
        obs_std=std,
        clip_obs=clip,
        action_low=low,
        action_high=high,
        u_max_v=float(U_MAX_V),
        alpha=float(env_cfg.alpha),
        wear_weight=float(env_cfg.wear_weight),
        omega_max=float(env_cfg.omega_max),
        safety_layer=safety or None,
    )


# -- ONNX ----------------------------------------------------------------------------------


def _onnx_activation(helper: Any, numpy_helper: Any, act: str, x: str, y: str, tag: str) -> list:
    if act == "Tanh":
        return [helper.make_node("Tanh", [x], [y], name=tag)]
    if act == "ReLU":
        return [helper.make_node("Relu", [x], [y], name=tag)]
    if act == "LeakyReLU":
        return [helper.make_node("LeakyRelu", [x], [y], alpha=_LEAKY_SLOPE, name=tag)]
    if act == "SiLU":
        return [
            helper.make_node("Sigmoid", [x], [f"{tag}_sig"], name=f"{tag}_sigmoid"),
            helper.make_node("Mul", [x, f"{tag}_sig"], [y], name=tag),
        ]
    # ELU (alpha 1): onnxruntime has no float64 Elu kernel
    return [
        helper.make_node("Greater", [x, "zero"], [f"{tag}_pos"], name=f"{tag}_greater"),
        helper.make_node("Exp", [x], [f"{tag}_exp"], name=f"{tag}_exp"),
        helper.make_node("Sub", [f"{tag}_exp", "one"], [f"{tag}_neg"], name=f"{tag}_expm1"),
        helper.make_node("Where", [f"{tag}_pos", x, f"{tag}_neg"], [y], name=tag),
    ]


def onnx_model(policy: ExportedPolicy) -> Any:
    """The ``onnx.ModelProto``: input ``observation`` (float64, ``[batch, n_obs]``, the raw
    observation), output ``u`` (float64, ``[batch, 1]``, volts); metadata
    :meth:`ExportedPolicy.metadata`.

    Raises:
        ExportError: the ``onnx`` package is missing (the ``export`` extra).
    """
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        raise ExportError(
            "--format onnx", "needs the onnx package: pip install 'aero2-mobo-rl[export]'"
        ) from None

    def const(name: str, value: Any) -> Any:
        return numpy_helper.from_array(np.asarray(value, np.float64), name)

    inits = [const("zero", 0.0), const("one", 1.0)] if policy.activation == "ELU" else []
    nodes = []
    x = "observation"
    if policy.obs_mean is not None:
        c = policy.clip_obs
        inits += [
            const("obs_mean", policy.obs_mean),
            const("obs_std", policy.obs_std),
            const("clip_lo", -c),
            const("clip_hi", c),
        ]
        nodes += [
            helper.make_node("Sub", [x, "obs_mean"], ["centred"], name="normalize_sub"),
            helper.make_node("Div", ["centred", "obs_std"], ["scaled"], name="normalize_div"),
            helper.make_node(
                "Clip", ["scaled", "clip_lo", "clip_hi"], ["normalized"], name="normalize_clip"
            ),
        ]
        x = "normalized"
    # SB3 feeds the network float32: VecNormalize.normalize_obs returns float32, the env's
    # observations are float32, and predict casts to float32 either way
    nodes += [
        helper.make_node("Cast", [x], ["input_f32"], to=TensorProto.FLOAT, name="to_float32"),
        helper.make_node(
            "Cast", ["input_f32"], ["network_input"], to=TensorProto.DOUBLE, name="to_float64"
        ),
    ]
    x = "network_input"
    last = len(policy.layers) - 1
    for k, (w, b) in enumerate(policy.layers):
        tag = "action_net" if k == last else f"policy_net_{k}"
        inits += [const(f"{tag}.weight", w), const(f"{tag}.bias", b)]
        out = "mean" if k == last else f"{tag}_linear"
        nodes.append(
            helper.make_node(
                "Gemm", [x, f"{tag}.weight", f"{tag}.bias"], [out], transB=1, name=f"{tag}_gemm"
            )
        )
        if k != last:
            x = f"{tag}_out"
            nodes += _onnx_activation(helper, numpy_helper, policy.activation, out, x, f"{tag}_act")
    inits += [
        const("action_low", policy.action_low),
        const("action_high", policy.action_high),
        const("u_max", policy.u_max_v),
    ]
    nodes += [
        helper.make_node("Clip", ["mean", "action_low", "action_high"], ["action"], name="clip"),
        helper.make_node("Mul", ["action", "u_max"], ["u"], name="volts"),
    ]
    graph = helper.make_graph(
        nodes,
        f"policy_{policy.trial_id}",
        [helper.make_tensor_value_info("observation", TensorProto.DOUBLE, ["batch", policy.n_obs])],
        [helper.make_tensor_value_info("u", TensorProto.DOUBLE, ["batch", 1])],
        initializer=inits,
        doc_string="raw observation (" + ", ".join(policy.observation_names) + ") -> u [V]",
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="aero2-mobo-rl",
        producer_version=_version(),
        doc_string=f"trial {policy.trial_id}: the deterministic PPO policy with its observation "
        "normalization and action scaling (python -m rl export)",
    )
    model.ir_version = _IR_VERSION
    helper.set_model_props(model, policy.metadata())
    onnx.checker.check_model(model, full_check=True)
    return model


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("aero2-mobo-rl")
    except PackageNotFoundError:
        return "0"


def write_onnx(policy: ExportedPolicy, out: str | os.PathLike[str]) -> Path:
    """Write :func:`onnx_model` to ``out`` atomically."""
    from records import atomic_text_file

    path = Path(out)
    blob = onnx_model(policy).SerializeToString()
    with atomic_text_file(path, binary=True) as f:
        f.write(blob)
    return path
