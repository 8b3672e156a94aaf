"""``python -m rl export --format fmu``: the policy as an FMI 2.0 co-simulation FMU in C.

The FMU is ``rl/_fmu/policy_controller.c`` (the FMI functions; what it computes
and when: the comment at its top) with ``policy_network.c`` generated here
from an :class:`~rl.exported_policy.ExportedPolicy`: every weight, bias and
normalization constant as a C double written with Python's ``repr`` (the
shortest decimal that reads back as the same double, so the C arrays hold the
saved float32 values exactly), the activation, and the variable table. It is
compiled the way the twin's C plant FMU is (:mod:`twin.exporters.c`: the
system C compiler, fmpy's FMI 2 headers, the same flags: no fast-math, no
fused multiply-adds) and zipped with the generated sources and
``modelDescription.xml``. Nothing at run time but libm.

Variables (value reference = index): one Real input per observation entry
(:func:`twin.env.observation_layout`'s names, dimensionless, the env's
scaling), except the observed reward weights ``alpha`` and ``wear_weight``:
tunable parameters in [0, 1] (start: the trial's), whose observation entry the
FMU forms as the env does (``2 w - 1``, rounded to float32); then the output
``u`` [V]. The GUID derives from the generated sources and the compiler, so
the same policy and toolchain give the same archive byte for byte.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shlex
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .exported_policy import ExportedPolicy, ExportError

__all__ = [
    "CONTROLLER_SOURCE",
    "MODEL_NAME",
    "WEIGHTS",
    "ControllerVariable",
    "build_controller_fmu",
    "controller_variables",
    "model_description",
    "network_source",
]

log = logging.getLogger("rl")

#: The FMU's model name and model identifier (``binaries/<platform>/PolicyController.so``).
MODEL_NAME = "PolicyController"
#: The hand-written FMI 2.0 part of the FMU (package data).
CONTROLLER_SOURCE = Path(__file__).resolve().parent / "_fmu" / "policy_controller.c"
NETWORK_FILE = "policy_network.c"
#: Observation entries that are reward weights: parameters in [0, 1], observed as ``2 w - 1``.
WEIGHTS = ("alpha", "wear_weight")
_GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
_C_ACTIVATION = {
    "Tanh": "return tanh(x);",
    "ReLU": "return x > 0.0 ? x : 0.0;",
    "LeakyReLU": "return x >= 0.0 ? x : 0.01 * x;",
    "ELU": "return x > 0.0 ? x : expm1(x);",
    "SiLU": "return x / (1.0 + exp(-x));",
}


@dataclass(frozen=True)
class ControllerVariable:
    """One variable of the controller FMU."""

    name: str
    causality: str
    """``"input"``, ``"parameter"`` or ``"output"``."""
    description: str
    unit: str
    start: float | None
    observation: int | None
    """The observation entry it gives (``None`` for the output)."""


def controller_variables(policy: ExportedPolicy) -> list[ControllerVariable]:
    """The FMU's variables in value-reference order: inputs, parameters, the output ``u``."""
    inputs, params = [], []
    for k, (name, definition) in enumerate(policy.observations):
        if name in WEIGHTS:
            start = policy.alpha if name == "alpha" else policy.wear_weight
            weight = "alpha" if name == "alpha" else "w"
            params.append(
                ControllerVariable(
                    name,
                    "parameter",
                    f"the reward weight {weight} in [0, 1]; observation entry {k} is {definition}",
                    "1",
                    start,
                    k,
                )
            )
        else:
            inputs.append(
                ControllerVariable(
                    name, "input", f"observation entry {k}: {definition}", "1", 0.0, k
                )
            )
    out = ControllerVariable(
        "u",
        "output",
        f"the commanded voltage: {policy.u_max_v!r} V times the clipped deterministic action",
        "V",
        None,
        None,
    )
    return [*inputs, *params, out]


def _c_double(x: float) -> str:
    x = float(x)
    if not np.isfinite(x):
        raise ExportError("policy", f"a constant of the policy is not finite ({x!r})")
    return repr(x)


def _c_array(name: str, values: np.ndarray, per_line: int = 4) -> list[str]:
    flat = [_c_double(v) for v in np.asarray(values, np.float64).ravel()]
    lines = [f"static const double {name}[{len(flat)}] = {{"]
    for i in range(0, len(flat), per_line):
        lines.append("    " + ", ".join(flat[i : i + per_line]) + ",")
    lines.append("};")
    return lines


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def network_source(policy: ExportedPolicy, guid: str = _GUID_PLACEHOLDER) -> str:
    """``policy_network.c``: the policy's constants and the variable table, as C."""
    variables = controller_variables(policy)
    widths = [policy.n_obs] + [int(w.shape[0]) for w, _ in policy.layers]
    obs_vr = [0] * policy.n_obs
    for vr, v in enumerate(variables):
        if v.observation is not None:
            obs_vr[v.observation] = vr
    kind = {"input": "PC_INPUT", "parameter": "PC_PARAMETER", "output": "PC_OUTPUT"}
    lines = [
        f"/* {NETWORK_FILE}: the policy of trial {policy.trial_id} ({policy.policy_file},",
        f" * sha256 {policy.policy_sha256}).",
        " * Generated by rl/export_fmu.py (python -m rl export --format fmu): do not edit. */",
        "",
        f'#define PC_MODEL_NAME "{MODEL_NAME}"',
        f'#define PC_GUID "{guid}"',
        f"#define PC_N_VARS {len(variables)}",
        f"#define PC_VR_U {len(variables) - 1}",
        f"#define PC_N_OBS {policy.n_obs}",
        f"#define PC_N_LAYERS {len(policy.layers)}",
        f"#define PC_MAX_WIDTH {max(widths)}",
        f"#define PC_NORMALIZE {int(policy.obs_mean is not None)}",
        f"#define PC_CLIP_OBS {_c_double(policy.clip_obs or 0.0)}",
        f"#define PC_ACTION_LOW {_c_double(policy.action_low)}",
        f"#define PC_ACTION_HIGH {_c_double(policy.action_high)}",
        f"#define PC_U_MAX {_c_double(policy.u_max_v)}",
        "",
        f"/* {policy.activation} */",
        "static double pc_activation(double x) { " + _C_ACTIVATION[policy.activation] + " }",
        "",
        f"static const int PC_WIDTH[PC_N_LAYERS + 1] = {{{', '.join(map(str, widths))}}};",
    ]
    zeros = np.zeros(policy.n_obs)
    lines += _c_array("PC_OBS_MEAN", policy.obs_mean if policy.obs_mean is not None else zeros)
    lines += _c_array("PC_OBS_STD", policy.obs_std if policy.obs_std is not None else zeros + 1)
    for k, (w, b) in enumerate(policy.layers):
        lines.append(f"/* layer {k}: {w.shape[1]} -> {w.shape[0]}, row-major W[out][in] */")
        lines += _c_array(f"PC_W{k}", w)
        lines += _c_array(f"PC_B{k}", b)
    n = len(policy.layers)
    lines += [
        "static const double *const PC_W[PC_N_LAYERS] = {"
        + ", ".join(f"PC_W{k}" for k in range(n))
        + "};",
        "static const double *const PC_B[PC_N_LAYERS] = {"
        + ", ".join(f"PC_B{k}" for k in range(n))
        + "};",
        "",
        "/* the variables, by value reference */",
        "static const double PC_START[PC_N_VARS] = {"
        + ", ".join(_c_double(v.start) if v.start is not None else "0.0" for v in variables)
        + "};",
        "static const unsigned char PC_CAUSALITY[PC_N_VARS] = {"
        + ", ".join(kind[v.causality] for v in variables)
        + "};",
        "static const char *const PC_NAME[PC_N_VARS] = {"
        + ", ".join(_c_string(v.name) for v in variables)
        + "};",
        "/* the value reference of each observation entry */",
        "static const unsigned PC_OBS_VR[PC_N_OBS] = {" + ", ".join(map(str, obs_vr)) + "};",
        "",
    ]
    return "\n".join(lines)


def model_description(
    policy: ExportedPolicy, guid: str = _GUID_PLACEHOLDER, generation_tool: str = "rl.export_fmu"
) -> str:
    """``modelDescription.xml`` (FMI 2.0 co-simulation) of the controller FMU."""
    from twin.exporters.c import cosimulation_element

    variables = controller_variables(policy)
    meta = policy.metadata()
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": MODEL_NAME,
            "guid": guid,
            "description": f"trial {policy.trial_id}: the deterministic PPO policy, raw "
            f"observation -> voltage (normalization: {meta['normalization']}; safety layer: "
            f"{meta['safety_layer']}; policy sha256 {policy.policy_sha256})",
            "author": "aero2-mobo-rl",
            "generationTool": generation_tool,
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    cosimulation_element(root, MODEL_NAME, CONTROLLER_SOURCE.name)
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted({v.unit for v in variables}):
        ET.SubElement(units, "Unit", name=unit)
    cats = ET.SubElement(root, "LogCategories")
    for name, text in (
        ("logStatusWarning", "Log messages with fmi2Warning status."),
        ("logStatusError", "Log messages with fmi2Error status (always sent)."),
        ("logAll", "Log all messages."),
    ):
        ET.SubElement(cats, "Category", name=name, description=text)
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": "0.1"})
    extra = ET.SubElement(root, "VendorAnnotations")
    tool = ET.SubElement(extra, "Tool", name="aero2-mobo-rl")
    ann = ET.SubElement(tool, "PolicyExport")
    for key, value in meta.items():
        ET.SubElement(ann, "Entry", key=key, value=value)
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        attrs = {
            "name": v.name,
            "valueReference": str(vr),
            "description": v.description,
            "causality": v.causality,
            "variability": {"input": "continuous", "parameter": "tunable", "output": "discrete"}[
                v.causality
            ],
        }
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        real = {"unit": v.unit}
        if v.start is not None:
            real["start"] = repr(float(v.start))
        if v.causality == "parameter":
            real.update(min="0.0", max="1.0")
        ET.SubElement(sv, "Real", real)
    ms = ET.SubElement(root, "ModelStructure")
    for tag in ("Outputs", "InitialUnknowns"):
        ET.SubElement(ET.SubElement(ms, tag), "Unknown", index=str(len(variables)))
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode", xml_declaration=False).join(
        ('<?xml version="1.0" encoding="UTF-8"?>\n', "\n")
    )


def build_controller_fmu(policy: ExportedPolicy, dest: str | os.PathLike[str]) -> Path:
    """Compile the controller FMU of ``policy`` and write it to ``dest`` (replaced atomically).

    Raises:
        ExportError: no C compiler, or it failed (the message carries its output).
    """
    import fmpy

    from twin.errors import BuildError
    from twin.exporters.base import write_zip
    from twin.exporters.c import (
        C_FLAGS,
        C_LIBS,
        compiler_version,
        find_c_compiler,
        fmi2_include_dir,
        no_compiler_reason,
    )

    compiler = find_c_compiler()
    if compiler is None:
        raise ExportError("--format fmu", f"needs a C compiler: {no_compiler_reason()}")
    try:
        version = compiler_version(compiler)
        include = fmi2_include_dir()
    except BuildError as exc:
        raise ExportError("--format fmu", str(exc)) from None
    shell = CONTROLLER_SOURCE.read_bytes()
    h = hashlib.sha256()
    for part in (shell, network_source(policy).encode(), " ".join((*C_FLAGS, *C_LIBS)).encode()):
        h.update(hashlib.sha256(part).digest())
    h.update(f"{version}\0{fmpy.platform}".encode())
    guid = (
        "{"
        + str(uuid.uuid5(uuid.NAMESPACE_URL, f"aero2-mobo-rl/{MODEL_NAME}/{h.hexdigest()}"))
        + "}"
    )
    network = network_source(policy, guid)
    dest = Path(dest)
    with tempfile.TemporaryDirectory(prefix="aero2_policy_cc_") as tmp:
        tmp = Path(tmp)
        src = tmp / CONTROLLER_SOURCE.name
        shutil.copy2(CONTROLLER_SOURCE, src)
        (tmp / NETWORK_FILE).write_text(network)
        lib = tmp / f"{MODEL_NAME}{fmpy.sharedLibraryExtension}"
        cmd = [*compiler, *C_FLAGS, "-I", str(include), "-o", str(lib), str(src), *C_LIBS]
        try:
            proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=600)
        except (OSError, subprocess.SubprocessError) as exc:
            raise ExportError("--format fmu", f"cannot run {shlex.join(cmd)}: {exc}") from None
        if proc.returncode != 0 or not lib.is_file():
            raise ExportError(
                "--format fmu",
                f"the C compiler failed (exit {proc.returncode}); command: {shlex.join(cmd)}\n"
                f"{(proc.stderr or proc.stdout)[-4000:]}",
            )
        if proc.stderr.strip():
            log.warning("the C compiler warned:\n%s", proc.stderr[-4000:])
        tool = f"aero2-mobo-rl rl.export_fmu (generated C; {version})"
        partial = dest.with_name(f".{dest.name}.{os.getpid()}.part")
        try:
            write_zip(
                partial,
                [
                    ("modelDescription.xml", model_description(policy, guid, tool).encode(), 0o644),
                    (f"binaries/{fmpy.platform}/{lib.name}", lib.read_bytes(), 0o755),
                    (f"sources/{CONTROLLER_SOURCE.name}", shell, 0o644),
                    (f"sources/{NETWORK_FILE}", network.encode(), 0o644),
                ],
            )
            os.replace(partial, dest)
        finally:
            partial.unlink(missing_ok=True)
    return dest
