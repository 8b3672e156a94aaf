"""The C FMU (``twin/_fmu/aero2pitch.c``): bit-for-bit the Python plant, FMI behaviour, the C exporter.

Every expected value comes from :mod:`twin.plant` (the Python plant, an
independent implementation the C file mirrors), never from the C code: the
same random input sequences, parameters, initial states, inner steps and
communication steps go through both, and every output must be *exactly*
equal (``==`` on doubles, no tolerance).
"""

from __future__ import annotations

import json
import logging
import math
import random
import shutil
import stat
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest

import twin.build as build
import twin.exporters.c as c_exporter
from twin.build import BuildError, build_fmu, find_c_compiler, select_exporter
from twin.cli import main
from twin.env import Aero2PitchEnv, NonFiniteStateError
from twin.errors import FMUCallError
from twin.fmu import FMU, validate_fmu
from twin.plant import FMU_VARIABLES, PARAMETER_DOC, Aero2Params, Aero2Plant
from twin.simulator import FMUPlant, PythonPlant

OUTS = ("theta", "omega", "power", "i0", "i1", "w0", "w1", "energy")
needs_cc = pytest.mark.skipif(
    find_c_compiler() is None, reason="no C compiler found ($CC, cc or gcc)"
)


# -- helpers -----------------------------------------------------------------------------------
def _python_outputs(p: Aero2Plant) -> tuple[float, ...]:
    return (p.theta, p.omega, p.power, p.i0, p.i1, p.w0, p.w1, p.energy)


def _ulps(a: float, b: float) -> int:
    ia, ib = (struct.unpack("<q", struct.pack("<d", x))[0] for x in (a, b))
    ia, ib = (i if i >= 0 else -(1 << 63) - i for i in (ia, ib))  # monotone in the double's value
    return abs(ia - ib)


def _same(a: float, b: float) -> bool:
    """Exactly equal, NaN equal to NaN (the Python plant returns NaN, so must the FMU)."""
    return a == b or (math.isnan(a) and math.isnan(b))


def assert_exact(got, expected, where: str) -> None:
    for name, g, e in zip(OUTS, got, expected, strict=True):
        if not _same(g, e):
            raise AssertionError(
                f"{where}: {name} = {g!r} from the FMU, {e!r} from the Python plant "
                f"({_ulps(g, e)} ulp apart)"
            )


def _random_episode(rng: random.Random):
    """Parameters, initial state, inner step and (u, dt) pairs: saturating voltages, odd steps."""
    params = {}
    if rng.random() < 0.7:
        defaults = Aero2Params()
        for name in rng.sample(sorted(PARAMETER_DOC), rng.randint(1, 6)):
            params[name] = getattr(defaults, name) * rng.uniform(0.3, 3.0)
        if rng.random() < 0.3:
            params["i_max"] = rng.uniform(0.2, 1.0)  # the current limit binds often
    start = {
        "theta0": rng.uniform(-1.2, 1.2),
        "omega0": rng.uniform(-2.0, 2.0) if rng.random() < 0.5 else 0.0,
        "inner_step": rng.choice([0.01, 0.01, 0.001, 0.0137, 0.03, 0.1, 0.007]),
    }
    steps = []
    for _ in range(rng.randint(100, 250)):
        r = rng.random()
        if r < 0.5:
            u = rng.uniform(-30.0, 30.0)  # beyond +-24 V: clipped
        elif r < 0.6:
            u = rng.choice([24.0, -24.0, 0.0, -0.0, 1e6, -1e9, math.inf, -math.inf])
        else:
            u = rng.gauss(6.0, 4.0)
        dt = rng.choice([0.1, 0.1, 0.05, 0.037, 0.0037, 0.013, 0.3, 0.1 + 1e-12, 0.03, 0.25])
        steps.append((u, dt))
    return params, start, steps


def _run_both(fmu: FMU, io, params, start, steps, where):
    fmu.initialize({**params, **start})
    plant = Aero2Plant(
        Aero2Params(**params),
        inner_step=start["inner_step"],
        theta0=start["theta0"],
        omega0=start["omega0"],
    )
    assert_exact(io.read(), _python_outputs(plant), f"{where}, after initialization")
    for k, (u, dt) in enumerate(steps):
        got = io.step([u], dt)
        plant.step(u, dt)
        assert_exact(got, _python_outputs(plant), f"{where}, step {k} (u = {u!r}, dt = {dt!r})")
    return len(steps)


# -- bit for bit the Python plant ---------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_random_episodes_equal_the_python_plant_exactly(c_fmu, seed):
    """Random parameters, initial states, inner steps, saturating inputs and step sizes; one
    instance re-initialized (fmi2Reset) between episodes."""
    rng = random.Random(1000 + seed)
    n = 0
    with FMU(c_fmu) as fmu:
        io = fmu.binding(["u"], list(OUTS))
        for episode in range(6):
            params, start, steps = _random_episode(rng)
            n += _run_both(
                fmu, io, params, start, steps, f"seed {seed}, episode {episode} {params} {start}"
            )
    assert n > 600


def test_the_pythonfmu_fmu_gives_the_same_numbers(c_fmu, python_fmu):
    """Both exporters are interchangeable: the pythonfmu FMU on the same sequences."""
    rng = random.Random(7)
    episodes = [_random_episode(rng) for _ in range(2)]
    for path in (c_fmu, python_fmu):
        with FMU(path) as fmu:
            io = fmu.binding(["u"], list(OUTS))
            for k, (params, start, steps) in enumerate(episodes):
                _run_both(fmu, io, params, start, steps[:80], f"{path.name} episode {k}")


def test_current_limit_and_full_voltage_exactly(c_fmu):
    """A full-voltage start sits on the current limit (i = +-i_max, P = 2 u_max i_max)."""
    with FMU(c_fmu) as fmu:
        io = fmu.binding(["u"], list(OUTS))
        start = {"theta0": 0.0, "omega0": 0.0, "inner_step": 0.01}
        _run_both(fmu, io, {}, start, [(30.0, 0.01)], "full voltage")
        assert (fmu.get("i0"), fmu.get("i1"), fmu.get("power")) == (2.0, -2.0, 96.0)  # on the limit
        _run_both(
            fmu, io, {"i_max": 0.5}, start, [(30.0, 0.01)] * 3 + [(-24.0, 0.1)] * 30, "i_max 0.5 A"
        )


def test_env_on_the_c_fmu_equals_the_python_backend(c_fmu):
    """Downstream: the gymnasium env on the C FMU and on PythonPlant, same seed and actions,
    randomized parameters and initial pitch: identical observations, rewards and infos."""
    cfg = dict(
        alpha=0.4, episode_seconds=20.0, param_ranges={"K_sp": (0.01, 0.03), "D_p": (5e-4, 2e-3)}
    )
    envs = [Aero2PitchEnv(fmu=str(c_fmu), **cfg), Aero2PitchEnv(backend="python", **cfg)]
    try:
        actions = np.random.default_rng(3).uniform(-1.2, 1.2, (450, 1)).astype(np.float32)
        traces = []
        for env in envs:
            obs, info = env.reset(seed=11)
            rows = [(obs.tolist(), sorted(info.items()))]
            for a in actions:
                obs, rew, _, trunc, info = env.step(a)
                rows.append((obs.tolist(), rew, sorted(info.items())))
                if trunc:
                    obs, info = env.reset()
                    rows.append((obs.tolist(), sorted(info.items())))
            traces.append(rows)
        assert traces[0] == traces[1]
    finally:
        for env in envs:
            env.close()


def test_fmu_plant_with_odd_communication_step_equals_python_plant(c_fmu):
    for dt in (0.037, 0.0037, 0.25):
        with FMUPlant(c_fmu, dt=dt) as fp:
            py = PythonPlant(dt=dt)
            a, b = (
                fp.reset(theta0=0.3, params={"k_f": 3e-6}),
                py.reset(theta0=0.3, params={"k_f": 3e-6}),
            )
            assert a == b
            for k in range(200):
                u = 20.0 * math.sin(0.1 * k)
                assert fp.step(u) == py.step(u), (dt, k)


# -- non-finite states: as the Python plant ----------------------------------------------------------
def test_nan_input_gives_nan_like_the_python_plant_with_one_warning(c_fmu, caplog):
    with FMU(c_fmu) as fmu, caplog.at_level(logging.WARNING, logger="twin.fmu"):
        io = fmu.binding(["u"], list(OUTS))
        fmu.initialize({"theta0": 0.2})
        plant = Aero2Plant(theta0=0.2)
        for u in (5.0, math.nan, 5.0, 5.0):
            got = io.step([u], 0.1)
            plant.step(u, 0.1)
            assert_exact(got, _python_outputs(plant), f"u = {u}")
        assert all(math.isnan(x) for x in got)
    warnings = [r.getMessage() for r in caplog.records if "not finite" in r.getMessage()]
    assert len(warnings) == 1 and "t = 0.2 s" in warnings[0], warnings


def test_overflow_to_inf_then_math_domain_error_like_the_python_plant(c_fmu):
    """One RK4 substep overflows theta to inf (returned, as by the Python plant); the next one
    would take sin(inf), where math.sin raises: the C FMU fails with fmi2Error and keeps the state."""
    start = {"theta0": 1e308, "omega0": 1e308, "inner_step": 0.1}
    plant = Aero2Plant(inner_step=0.1, theta0=1e308, omega0=1e308)
    with FMU(c_fmu) as fmu:
        io = fmu.binding(["u"], list(OUTS))
        fmu.initialize(start)
        got = io.step([0.0], 0.1)
        plant.step(0.0, 0.1)
        assert_exact(got, _python_outputs(plant), "overflow step")
        assert got[0] == math.inf
        with pytest.raises(ValueError, match="math domain error"):
            plant.step(0.0, 0.1)
        with pytest.raises(FMUCallError) as err:
            io.step([0.0], 0.1)
        e = err.value
        assert (e.call, e.status) == ("fmi2DoStep", 3)
        assert "the FMU said: [ERROR] fmi2DoStep: the state diverged" in str(e)
        assert "math domain error" in str(e) and "substep 1 of 1" in str(e)
        assert_exact(io.read(), _python_outputs(plant), "state kept after the refused step")
        fmu.initialize()  # an error is recoverable: reset and start over
        assert io.step([6.0], 0.1)[0] == pytest.approx(0.0, abs=1e-3)


def test_absurd_parameters_fail_where_the_python_plant_raises(c_fmu):
    params = {"J_p": 1e-300}
    plant = Aero2Plant(Aero2Params(**params), theta0=0.1)
    with pytest.raises(ValueError, match="math domain error"):
        plant.step(10.0, 0.1)
    with FMU(c_fmu) as fmu:
        fmu.initialize({**params, "theta0": 0.1})
        io = fmu.binding(["u"], ["theta", "omega"])
        with pytest.raises(FMUCallError, match=r"status 3 \(error\) at t = 0 s.*diverged"):
            io.step([10.0], 0.1)
        assert io.read() == (plant.theta, plant.omega) == (0.1, 0.0)


@pytest.mark.parametrize("theta0_deg", [math.nan, math.inf])
@pytest.mark.parametrize("backend", ["c", "python"])
def test_env_raises_non_finite_state_error(c_fmu, backend, theta0_deg):
    kw = {"fmu": str(c_fmu)} if backend == "c" else {"backend": "python"}
    with Aero2PitchEnv(alpha=0.5, **kw) as env:
        with pytest.raises(NonFiniteStateError, match="non-finite plant signal at t = 0 s") as err:
            env.reset(seed=0, options={"theta0_deg": theta0_deg})
    e = err.value
    assert (e.variable, e.time) == ("theta", 0.0) and not math.isfinite(e.value)
    if backend == "c":  # the FMU, its variable and the map key that named it
        assert e.fmu == f"Aero2Pitch ({c_fmu.name})" and e.key == "signals.theta"
        assert "output 'theta' (named by" in str(e) and "[signals.theta]" in str(e)


# -- FMI behaviour ---------------------------------------------------------------------------------
def test_many_independent_instances_in_one_process(c_fmu):
    fmus = [FMU(c_fmu, instance_name=f"i{k}") for k in range(12)]
    try:
        plants, ios = [], []
        for k, fmu in enumerate(fmus):
            fmu.initialize({"theta0": 0.05 * k, "K_sp": 0.01 + 0.002 * k})
            plants.append(Aero2Plant(Aero2Params(K_sp=0.01 + 0.002 * k), theta0=0.05 * k))
            ios.append(fmu.binding(["u"], list(OUTS)))
        for step in range(50):  # interleaved
            for k in range(len(fmus)):
                u = (k - 6) * 3.0 + math.sin(step)
                got = ios[k].step([u], 0.1)
                plants[k].step(u, 0.1)
                assert_exact(got, _python_outputs(plants[k]), f"instance {k}, step {step}")
    finally:
        for fmu in fmus:
            fmu.close()


def test_parameters_and_initial_state_set_before_initialization_take_effect(c_fmu):
    with FMU(c_fmu) as fmu:
        fmu.initialize(
            {"theta0": -0.4, "omega0": 0.3, "inner_step": 0.05, "u_max": 12.0, "R_m": 4.0}
        )
        assert (fmu.get("theta"), fmu.get("omega"), fmu.get("w0")) == (-0.4, 0.3, 0.0)
        io = fmu.binding(["u"], list(OUTS))
        plant = Aero2Plant(
            Aero2Params(u_max=12.0, R_m=4.0), inner_step=0.05, theta0=-0.4, omega0=0.3
        )
        for _ in range(20):
            got = io.step([20.0], 0.1)
            plant.step(20.0, 0.1)
        assert_exact(got, _python_outputs(plant), "u_max = 12 V, R_m = 4 Ohm")
        assert (
            fmu.get("u_max") == 12.0 and fmu.get("inner_step") == 0.05
        )  # parameters stay readable


def test_reset_restores_the_start_values(c_fmu):
    with FMU(c_fmu) as fmu:
        fmu.initialize({"K_sp": 0.013, "theta0": 0.2, "inner_step": 0.001})
        fmu.step(0.5)
        fmu.reset()  # no start values: the model description's
        for var in FMU_VARIABLES:
            if var.start is not None:
                assert fmu.get(var.name) == var.start, var.name
        io = fmu.binding(["u"], list(OUTS))
        _run_both(
            fmu,
            io,
            {},
            {"theta0": 0.0, "omega0": 0.0, "inner_step": 0.01},
            [(6.0, 0.1)] * 10,
            "after reset",
        )


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf, -math.inf])
def test_bad_step_size_is_an_error_with_a_message_never_a_crash(c_fmu, dt):
    with FMU(c_fmu) as fmu:
        fmu.initialize()
        io = fmu.binding(["u"], ["theta"])
        io.step([6.0], 0.1)
        io.step([6.0], 0.1)
        with pytest.raises(FMUCallError) as err:
            fmu.step(dt)
        e = err.value
        assert (e.call, e.status, e.time) == ("fmi2DoStep", 3, pytest.approx(0.2))
        assert f"step size must be positive and finite, got {dt!r} (at t = 0.2 s)" in str(e)
        with pytest.raises(FMUCallError, match=r"status error; call initialize\(\) first"):
            io.step([6.0], 0.1)
        fmu.initialize()  # fmi2Reset leaves the error state: a fresh run
        fresh = Aero2Plant()
        fresh.step(6.0, 0.1)
        assert io.step([6.0], 0.1) == (fresh.theta,)


def test_a_step_needing_too_many_substeps_is_refused(c_fmu):
    with FMU(c_fmu) as fmu:
        fmu.initialize({"inner_step": 1e-300})
        with pytest.raises(FMUCallError, match="RK4 substeps, more than 1e"):
            fmu.step(0.1)


def test_invalid_parameters_are_refused_at_initialization(c_fmu):
    """Aero2Params' and Aero2Plant's own checks and words, as an fmi2Error; recoverable."""
    cases = [
        ("K_sp", -1.0),
        ("J_r", math.nan),
        ("i_max", 0.0),
        ("u_max", math.inf),
        ("inner_step", 0.0),
    ]
    with FMU(c_fmu) as fmu:
        for name, value in cases:
            with pytest.raises(ValueError) as py_err:  # what the Python plant says
                Aero2Plant(inner_step=value) if name == "inner_step" else Aero2Params(
                    **{name: value}
                )
            with pytest.raises(FMUCallError) as err:
                fmu.initialize({name: value})
            e = err.value
            assert (e.call, e.status) == ("fmi2ExitInitializationMode", 3)
            assert f"the FMU said: [ERROR] fmi2ExitInitializationMode: {py_err.value}" in str(e)
        fmu.initialize({"K_sp": 0.013})  # valid values after an error work: fmi2Reset first
        assert fmu.get("K_sp") == 0.013


def test_fixed_parameters_cannot_be_set_after_initialization(c_fmu):
    with FMU(c_fmu) as fmu:
        fmu.initialize()
        fmu.step(0.1)
        with pytest.raises(FMUCallError) as err:
            fmu.set("K_sp", 0.013)
        assert err.value.status == 3 and err.value.call == "fmi2SetReal"
        assert (
            "'K_sp' (value reference 2) is a fixed parameter and cannot be set in step mode"
            in str(err.value)
        )
        assert fmu.get("K_sp") == 0.0204  # unchanged, still readable
        fmu.initialize({"K_sp": 0.013})
        assert fmu.get("K_sp") == 0.013


def test_unknown_value_reference_and_setting_an_output(c_fmu, edit_fmu):
    """A model description that does not match the binary: the C FMU names the problem."""
    bad_vr = edit_fmu(
        c_fmu,
        xml=lambda x: x.replace('name="w1" valueReference="22"', 'name="w1" valueReference="99"'),
    )
    with FMU(bad_vr) as fmu:
        fmu.initialize()
        with pytest.raises(
            FMUCallError,
            match=r"fmi2GetReal: no Real variable with value reference 99 "
            r"\(Aero2Pitch has 0 to 23\)",
        ):
            fmu.get("w1")
    as_input = edit_fmu(
        c_fmu,
        xml=lambda x: x.replace(
            'name="theta" valueReference="16" description="pitch angle, positive = front rotor up [rad]" '
            'causality="output"',
            'name="theta" valueReference="16" description="x" causality="input"',
        ),
    )
    with FMU(as_input) as fmu:
        with pytest.raises(
            FMUCallError, match=r"'theta' \(value reference 16\) is an output and cannot be set"
        ):
            fmu.set("theta", 1.0)


# -- the raw FMI interface, through fmpy -------------------------------------------------------------
class _Raw:
    """fmpy's FMU2Slave on an extracted C FMU, with the log messages collected."""

    def __init__(self, fmu: Path, tmp: Path, instantiate: bool = True):
        import ctypes

        import fmpy
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        from fmpy.logging import addLoggerProxy

        md = fmpy.read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.unzip = tmp / f"x{id(self)}"
        fmpy.extract(str(fmu), unzipdir=str(self.unzip))
        self.messages: list[tuple[int, str]] = []
        self.guid = md.guid
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(self.unzip),
            modelIdentifier="Aero2Pitch",
            instanceName="raw",
        )
        callbacks = fmi2CallbackFunctions()
        # the FMU always passes its message as the one "%s" argument; fmpy's proxy formats it
        callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, name, status, cat, msg: self.messages.append((status, msg.decode()))
        )
        addLoggerProxy(ctypes.byref(callbacks))
        self.callbacks = callbacks
        if instantiate:
            self.slave.instantiate(callbacks=callbacks, loggingOn=False)  # errors are sent anyway

    def call(self, name: str, *args):
        """The FMI function's status (fmpy raises above warning; return the status instead)."""
        from fmpy.fmi1 import FMICallException

        try:
            getattr(self.slave, name)(*args)
            return 0
        except FMICallException as exc:
            return exc.status


@needs_cc
def test_raw_lifecycle_terminate_and_states(c_fmu, tmp_path):
    raw = _Raw(c_fmu, tmp_path)
    s, vr = raw.slave, raw.vr
    assert raw.call("doStep", 0.0, 0.1) == 3  # before initialization
    assert "fmi2DoStep called in the instantiated state" in raw.messages[-1][1]
    assert raw.call("reset") == 0
    assert raw.call("setupExperiment", None, 0.0) == 0
    assert raw.call("enterInitializationMode") == 0
    s.setReal([vr["theta0"]], [0.3])
    assert s.getReal([vr["theta"]]) == [0.3]  # initial unknowns are computed in initialization mode
    assert raw.call("exitInitializationMode") == 0
    s.setReal([vr["u"]], [6.0])
    assert raw.call("doStep", 0.0, 0.1) == 0
    assert (
        s.getInteger([]) == [] and s.getBoolean([]) == []
    )  # no such variables, nothing asked: fine
    assert raw.call("getInteger", [0]) == 3 and "has no Integer variables" in raw.messages[-1][1]
    assert raw.call("terminate") == 3  # in the error state since the last call: only reset helps
    assert "error state" in raw.messages[-1][1]
    assert raw.call("reset") == 0
    assert raw.call("setupExperiment", None, 0.0) == 0
    assert raw.call("enterInitializationMode") == 0
    assert raw.call("exitInitializationMode") == 0
    assert raw.call("doStep", 0.0, 0.1) == 0
    assert raw.call("terminate") == 0
    assert (
        raw.call("doStep", 0.1, 0.1) == 3
        and "fmi2DoStep called in the terminated state" in raw.messages[-1][1]
    )
    assert s.getReal([vr["theta"], vr["u"]]) == [
        0.0,
        0.0,
    ]  # getters still answer (reset: theta0 = u = 0)
    assert raw.call("reset") == 0
    assert raw.call("setDebugLogging", True, ["logAll"]) == 0
    assert raw.call("setDebugLogging", True, ["logEverything"]) == 3
    assert "unknown log category 'logEverything'" in raw.messages[-1][1]
    assert raw.call("reset") == 0
    assert (
        raw.call("getFMUstate") == 3 and "fmi2GetFMUstate is not supported" in raw.messages[-1][1]
    )
    s.freeInstance()
    assert all(status in (1, 3) for status, _ in raw.messages)


@needs_cc
def test_raw_instantiate_refuses_a_wrong_guid_or_model_exchange(c_fmu, tmp_path):
    import ctypes

    from fmpy.fmi2 import fmi2CoSimulation, fmi2ModelExchange

    raw = _Raw(c_fmu, tmp_path, instantiate=False)
    for kind, guid, text in [
        (fmi2CoSimulation, b"{not-this-one}", "GUID '{not-this-one}' does not match"),
        (fmi2ModelExchange, raw.guid.encode(), "co-simulation FMU only"),
    ]:
        comp = raw.slave.fmi2Instantiate(
            b"x", kind, guid, b"", ctypes.byref(raw.callbacks), False, False
        )
        assert not comp
        assert text in raw.messages[-1][1]
    comp = raw.slave.fmi2Instantiate(
        b"x", fmi2CoSimulation, raw.guid.encode(), b"", None, False, False
    )
    assert comp  # no callbacks at all: works, silently
    raw.slave.fmi2FreeInstance(comp)
    raw.slave.freeLibrary()


# -- the FMU file ------------------------------------------------------------------------------------
def test_fmu_contents_model_description_and_validation(c_fmu, python_fmu):
    assert validate_fmu(c_fmu) == []
    with zipfile.ZipFile(c_fmu) as z:
        names = set(z.namelist())
        assert names == {
            "modelDescription.xml",
            "binaries/linux64/Aero2Pitch.so",
            "sources/aero2pitch.c",
            "sources/aero2pitch_model.h",
        }
        assert z.read("sources/aero2pitch.c") == build.C_SOURCE.read_bytes()
        header = z.read("sources/aero2pitch_model.h").decode()
    with FMU(c_fmu) as c, FMU(python_fmu) as py:
        assert c.generation_tool.startswith("aero2-mobo-rl twin.build (hand-written C")
        assert c.model_description.guid in header
        cs = c.model_description.coSimulation
        assert cs.canHandleVariableCommunicationStepSize and not cs.canGetAndSetFMUstate
        same = ("name", "value_reference", "type", "causality", "variability")
        assert [[getattr(v, a) for a in same] for v in c.variables.values()] == [
            [getattr(v, a) for a in same] for v in py.variables.values()
        ]
        for name, v in c.variables.items():  # the same start values, as doubles
            w = py.variables[name]
            assert (v.start is None) == (w.start is None), name
            if v.start is not None:
                assert float(v.start) == float(w.start), name
        assert c.variables["J_r"].unit == "kg.m2" and c.variables["theta"].unit == "rad"
        assert [v.name for v in c.variables.values()] == [v.name for v in FMU_VARIABLES]


def test_guid_and_fingerprint_are_deterministic(c_fmu, tmp_path):
    again = build_fmu(tmp_path, exporter="c").path
    with FMU(c_fmu) as a, FMU(again) as b:
        assert a.model_description.guid == b.model_description.guid
    with zipfile.ZipFile(c_fmu) as za, zipfile.ZipFile(again) as zb:
        for name in za.namelist():  # the same sources and toolchain give the same archive
            assert za.read(name) == zb.read(name), name


@pytest.mark.skipif(
    shutil.which("cmake") is None, reason="cmake not found (fmpy recompiles sources/ with cmake)"
)
def test_sources_recompile_elsewhere_with_fmpy(c_fmu, tmp_path):
    """``sources/`` is enough to rebuild the binary (fmpy's own CMake build, no -lm, no -ffp-contract)."""
    from fmpy.build import build_platform_binary

    unzip = tmp_path / "unzipped"
    with zipfile.ZipFile(c_fmu) as z:
        z.extractall(unzip)
    so = unzip / "binaries" / "linux64" / "Aero2Pitch.so"
    so.unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzip, build_dir=tmp_path / "cmake")
    assert so.is_file()
    rebuilt = tmp_path / "rebuilt.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzip)
    rebuilt.with_suffix(".zip").rename(rebuilt)
    rng = random.Random(5)
    params, start, steps = _random_episode(rng)
    with FMU(rebuilt) as fmu:
        _run_both(
            fmu, fmu.binding(["u"], list(OUTS)), params, start, steps, "recompiled from sources/"
        )


# -- the C exporter ----------------------------------------------------------------------------------
def _fake_tool(tmp_path: Path, name: str, body: str) -> Path:
    tool = tmp_path / "fakebin" / name
    tool.parent.mkdir(exist_ok=True)
    tool.write_text("#!/bin/sh\n" + body)
    tool.chmod(tool.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return tool


def test_find_c_compiler_order(monkeypatch):
    paths = {
        "cc": "/usr/bin/cc",
        "gcc": "/usr/bin/gcc",
        "clang": "/opt/clang/bin/clang",
        "ccache": "/usr/bin/ccache",
    }
    which = paths.get
    assert find_c_compiler(which, {}) == ["/usr/bin/cc"]
    assert find_c_compiler(lambda n: None if n == "cc" else which(n), {}) == ["/usr/bin/gcc"]
    assert find_c_compiler(which, {"CC": "clang"}) == ["/opt/clang/bin/clang"]
    assert find_c_compiler(which, {"CC": "ccache gcc -m64"}) == ["/usr/bin/ccache", "gcc", "-m64"]
    assert find_c_compiler(which, {"CC": "icc"}) == [
        "/usr/bin/cc"
    ]  # not found: skipped (and logged)
    assert find_c_compiler(lambda n: None, {"CC": "icc"}) is None


def test_auto_prefers_omc_then_c_then_pythonfmu(monkeypatch):
    monkeypatch.delenv("CC", raising=False)
    assert select_exporter("auto", which={"omc": "/x/omc", "cc": "/x/cc"}.get) == "openmodelica"
    assert select_exporter("auto", which={"cc": "/x/cc"}.get) == "c"
    assert select_exporter("auto", which={"gcc": "/x/gcc"}.get) == "c"
    assert select_exporter("auto", which=lambda n: None) == "pythonfmu"
    assert select_exporter("c", which={"cc": "/x/cc", "omc": "/x/omc"}.get) == "c"


def test_c_without_a_compiler_is_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, gcc or omc anywhere
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(
        BuildError,
        match=r"exporter 'c' requested but no C compiler found: \$CC is not set, "
        r"and neither 'cc' nor 'gcc' is on PATH",
    ):
        build_fmu(tmp_path / "out", exporter="c")
    monkeypatch.setenv("CC", "clang-99")
    assert main(["build", "--exporter", "c", "--build-dir", str(tmp_path / "x")]) == 2
    assert "$CC='clang-99' is not on PATH" in capsys.readouterr().err
    assert not (tmp_path / "x" / "Aero2Pitch.fmu").exists()
    monkeypatch.delenv("CC")
    assert build_fmu(tmp_path / "py").exporter == "pythonfmu"  # auto falls back


@needs_cc
def test_compiler_failure_shows_its_stderr_and_leaves_no_fmu(tmp_path, monkeypatch):
    bad = tmp_path / "aero2pitch.c"
    bad.write_text(
        build.C_SOURCE.read_text().replace("static double py_max", "static double py_max oops", 1)
    )
    monkeypatch.setattr(c_exporter, "C_SOURCE", bad)
    out = tmp_path / "out"
    with pytest.raises(BuildError) as err:
        build_fmu(out, exporter="c")
    text = str(err.value)
    assert f"failed to compile {bad} (exit 1)" in text and "error:" in text and "oops" in text
    assert "-ffp-contract=off" in text  # the command is shown
    assert not any(out.glob("*.fmu")) and not (out / "Aero2Pitch.fmu.json").exists()


def test_a_failing_compiler_program(tmp_path, monkeypatch):
    cc = _fake_tool(
        tmp_path,
        "fakecc",
        'if [ "$1" = "--version" ]; then echo "fakecc 1.0"; exit 0; fi\n'
        'echo "fakecc: internal compiler error: out of luck" >&2\nexit 4\n',
    )
    monkeypatch.setenv("CC", str(cc))
    with pytest.raises(
        BuildError, match=r"(?s)fakecc failed to compile .*aero2pitch\.c \(exit 4\).*out of luck"
    ):
        build_fmu(tmp_path / "out", exporter="c")
    assert not (tmp_path / "out" / "Aero2Pitch.fmu").exists()


@needs_cc
def test_rebuilds_when_source_flags_or_compiler_version_change(tmp_path, monkeypatch):
    out = tmp_path / "out"
    first = build_fmu(out, exporter="c")
    assert first.rebuilt and first.describe().endswith("[c, built]")
    stamp = json.loads((out / "Aero2Pitch.fmu.json").read_text())
    assert (
        stamp["exporter"] == "c" and stamp["compiler"] and "-ffp-contract=off" in stamp["command"]
    )
    assert not build_fmu(out, exporter="c").rebuilt

    edited = tmp_path / "aero2pitch.c"
    edited.write_text(build.C_SOURCE.read_text() + "\n/* an edit */\n")
    monkeypatch.setattr(c_exporter, "C_SOURCE", edited)
    assert build_fmu(out, exporter="c").rebuilt
    with zipfile.ZipFile(out / "Aero2Pitch.fmu") as z:
        assert z.read("sources/aero2pitch.c").decode().endswith("/* an edit */\n")
    assert not build_fmu(out, exporter="c").rebuilt
    monkeypatch.undo()

    monkeypatch.setattr(c_exporter, "C_FLAGS", (*c_exporter.C_FLAGS, "-g"))
    assert build_fmu(out, exporter="c").rebuilt
    monkeypatch.undo()

    real = find_c_compiler()
    cc = _fake_tool(
        tmp_path,
        "wrapcc",
        f'if [ "$1" = "--version" ]; then echo "wrapcc 2.0"; exit 0; fi\nexec {real[0]} "$@"\n',
    )
    monkeypatch.setenv("CC", str(cc))
    rebuilt = build_fmu(out, exporter="c")
    assert rebuilt.rebuilt
    with FMU(rebuilt.path) as fmu:
        assert "wrapcc 2.0" in fmu.generation_tool
    assert json.loads((out / "Aero2Pitch.fmu.json").read_text())["compiler"] == "wrapcc 2.0"
    monkeypatch.delenv("CC")
    assert build_fmu(out, exporter="c").rebuilt  # back to the real compiler
    assert build_fmu(out, exporter="pythonfmu").rebuilt  # another exporter is another FMU
    assert build_fmu(out, exporter="c").rebuilt


@needs_cc
def test_default_build_is_the_c_fmu_here(tmp_path, monkeypatch):
    if shutil.which("omc"):
        pytest.skip("omc is on PATH: auto picks OpenModelica")
    result = build_fmu(tmp_path)
    assert result.exporter == "c"
    assert main(["build", "--build-dir", str(tmp_path)]) == 0


def test_model_header_and_description_come_from_one_table():
    header = build.c_model_header("{g}")
    md = build.c_model_description("{g}", "tool")
    for k, var in enumerate(FMU_VARIABLES):
        assert f"#define A2_VR_{var.name} {k} " in header
        assert f'name="{var.name}" valueReference="{k}"' in md
        if var.start is not None:
            assert f"    {var.start!r}, /* {var.name} */" in header
    assert '#define A2_GUID "{g}"' in header and 'guid="{g}"' in md


@needs_cc
def test_the_c_source_compiles_without_warnings(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="twin.exporters.c"):
        build_fmu(tmp_path, exporter="c")
    assert not [r for r in caplog.records if "warned compiling" in r.getMessage()], caplog.text


@needs_cc
def test_concurrent_builds_into_one_folder(tmp_path):
    """Trial workers may build the default FMU at the same time: every build succeeds, the FMU works."""
    import subprocess
    import sys

    code = (
        "import sys; from twin.build import build_fmu; "
        "print(build_fmu(sys.argv[1], exporter='c', force=True).describe())"
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(tmp_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Aero2Pitch.fmu", "Aero2Pitch.fmu.json"]
    assert json.loads((tmp_path / "Aero2Pitch.fmu.json").read_text())["exporter"] == "c"
    assert validate_fmu(tmp_path / "Aero2Pitch.fmu") == []
