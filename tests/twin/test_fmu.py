"""The fmpy adapter: typed errors for bad input, lifecycle, FMI 2.0 and FMI 3.0."""

from __future__ import annotations

import ctypes
import math
import os
import re

import numpy as np
import pytest

from twin.errors import (
    FMUCallError,
    ModelDescriptionError,
    NotAnFMUError,
    PlatformError,
    UnsupportedFMUError,
    VariableKindError,
    VariableMapError,
    VariableNotFoundError,
)
from twin.fmu import FMU, validate_fmu
from twin.simulator import FMUPlant


# -- files that are not (usable) FMUs ---------------------------------------------
def test_file_not_found(tmp_path):
    missing = tmp_path / "nope.fmu"
    with pytest.raises(NotAnFMUError, match="file not found") as err:
        FMU(missing)
    assert err.value.path == missing and str(missing) in str(err.value)


def test_not_a_zip(tmp_path):
    bogus = tmp_path / "bogus.fmu"
    bogus.write_text("this is not an FMU")
    with pytest.raises(NotAnFMUError, match="not a zip archive, so not an FMU"):
        FMU(bogus)


def test_zip_without_model_description(twin_fmu, edit_fmu):
    with pytest.raises(ModelDescriptionError, match="the archive has no modelDescription.xml"):
        FMU(edit_fmu(twin_fmu, drop="modelDescription.xml"))


def test_broken_xml(twin_fmu, edit_fmu):
    broken = edit_fmu(twin_fmu, xml=lambda x: x[: len(x) // 2])
    with pytest.raises(
        ModelDescriptionError, match="modelDescription.xml is not well-formed XML"
    ) as err:
        FMU(broken)
    assert err.value.path == broken
    not_fmi = edit_fmu(twin_fmu, xml=lambda x: "<?xml version='1.0'?><html/>")
    with pytest.raises(ModelDescriptionError, match="no <fmiModelDescription fmiVersion=...> root"):
        FMU(not_fmi)


def test_fmi1_is_unsupported(twin_fmu, edit_fmu):
    old = edit_fmu(twin_fmu, xml=lambda x: x.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'))
    with pytest.raises(
        UnsupportedFMUError, match=r"FMI 1\.0 is not supported \(use FMI 2\.0 or 3\.0\)"
    ):
        FMU(old)


def test_model_exchange_only(twin_fmu, edit_fmu):
    me_only = edit_fmu(
        twin_fmu,
        xml=lambda x: re.sub(
            r"<CoSimulation [^>]*/>|<CoSimulation .*?</CoSimulation>",
            '<ModelExchange modelIdentifier="Aero2Pitch"/>',
            x,
            flags=re.S,
        ),
    )
    with pytest.raises(
        UnsupportedFMUError, match=r"no co-simulation interface \(the FMU offers: modelExchange\)"
    ):
        FMU(me_only)


def test_no_binary_for_this_platform(python_fmu, edit_fmu):
    stripped = edit_fmu(python_fmu, drop="binaries/linux64/")  # pythonfmu also ships a win64 binary
    with pytest.raises(
        PlatformError, match=r"no binary for platform 'linux64' \(the FMU has: win64\)"
    ) as err:
        FMU(stripped)
    assert err.value.platform == "linux64" and err.value.available == ["win64"]


def test_no_binary_for_this_platform_fmi3(fmi3_fmu, edit_fmu):
    stripped = edit_fmu(fmi3_fmu, drop="binaries/x86_64-linux/")
    with pytest.raises(
        PlatformError, match=r"platform 'x86_64-linux' \(the FMU has: x86_64-windows\)"
    ):
        FMU(stripped)


# -- variables -------------------------------------------------------------------
def test_unknown_variable_lists_the_available_ones(twin_fmu):
    with FMU(twin_fmu) as fmu:
        with pytest.raises(VariableNotFoundError) as err:
            fmu.variable("pitch")
        msg = str(err.value)
        assert "Aero2Pitch" in msg and "no variable named 'pitch'" in msg
        for listed in ("u (input)", "theta (output)", "K_sp (parameter)", "theta0 (parameter)"):
            assert listed in msg
        assert ("omega", "output") in err.value.available
        assert isinstance(err.value, KeyError)
        with pytest.raises(VariableNotFoundError, match="no variable named 'pitch'"):
            fmu.binding(inputs=["u"], outputs=["pitch"])


def test_wrong_causality(twin_fmu):
    with FMU(twin_fmu) as fmu:
        with pytest.raises(
            VariableKindError, match=r"variable 'theta' has causality 'output', expected input"
        ):
            fmu.binding(inputs=["theta"], outputs=["omega"])
        with pytest.raises(
            VariableKindError, match=r"'u' has causality 'input', expected output or local"
        ):
            fmu.binding(inputs=["u"], outputs=["u"])
        with pytest.raises(
            VariableKindError, match=r"'power' has causality 'output' and cannot be set"
        ):
            fmu.set("power", 1.0)


def test_wrong_type(fmi3_fmu):
    with FMU(fmi3_fmu) as fmu:
        assert fmu.variables["steps_taken"].type == "Int32"
        with pytest.raises(
            VariableKindError, match=r"'steps_taken' is of type Int32, expected a real"
        ):
            fmu.binding(inputs=["drive"], outputs=["steps_taken"])


def test_variable_map_naming_a_missing_or_mistyped_variable(fmi3_fmu, twin_fmu, tmp_path):
    with pytest.raises(VariableNotFoundError, match=r"no variable named 'u'.*drive \(input\)"):
        FMUPlant(fmi3_fmu)  # no map beside it: the built-in names do not exist there
    bad = tmp_path / "bad.toml"
    bad.write_text('[signals]\ninput = "drive"\ntheta = "steps_taken"\nomega = "pitch_rate_deg"\n')
    with pytest.raises(VariableKindError, match="is of type Int32"):
        FMUPlant(fmi3_fmu, bad)


# -- failing FMI calls --------------------------------------------------------------
def test_failing_initialization_names_fmu_call_time_and_cause(python_fmu):
    """A fatal status (pythonfmu turns the slave's exception into fmi2Fatal): the instance is
    unusable afterwards. The C FMU's fmi2Error path is tested in test_cfmu.py."""
    with FMU(python_fmu) as fmu:
        with pytest.raises(FMUCallError) as err:
            fmu.initialize({"K_sp": -1.0})
        e = err.value
        assert (e.call, e.time, e.status) == ("fmi2ExitInitializationMode", 0.0, 4)
        assert "Aero2Pitch (" in e.fmu
        assert "K_sp must be a finite positive number" in str(e)  # the slave's own exception
        with pytest.raises(FMUCallError, match="status fatal; the instance is unusable"):
            fmu.initialize()


def test_failing_do_step_names_the_time(python_fmu):
    with FMU(python_fmu) as fmu:
        fmu.initialize()
        for _ in range(3):
            fmu.step(0.1)
        with pytest.raises(FMUCallError) as err:
            fmu.step(0.0)  # the slave's RK4 rejects a zero step
        e = err.value
        assert e.call == "fmi2DoStep" and e.time == pytest.approx(0.3) and e.status == 4
        assert re.search(
            r"Aero2Pitch \(.*\): fmi2DoStep failed with status 4 \(fatal\) at t = 0\.3 s", str(e)
        )
        assert "step size must be positive" in str(e)


def test_failing_do_step_through_binding_fmi3(fmi3_fmu):
    with FMU(fmi3_fmu) as fmu:
        fmu.initialize()
        io = fmu.binding(["drive"], ["pitch_deg"])
        io.step([0.1], 0.1)
        io.step([0.1], 0.1)
        with pytest.raises(FMUCallError) as err:
            io.step([2000.0], 0.1)  # the test slave raises above 1000
        e = err.value
        assert e.call == "fmi3DoStep" and e.time == pytest.approx(0.2)
        assert "PitchDeg" in e.fmu and "drive 2000.0 out of range" in str(e)
        with pytest.raises(FMUCallError, match="unusable"):
            io.step([0.1], 0.1)


def test_calls_out_of_order(twin_fmu):
    fmu = FMU(twin_fmu)
    with pytest.raises(FMUCallError, match=r"doStep failed at t = 0 s: call initialize\(\) first"):
        fmu.step(0.1)
    io = fmu.binding(["u"], ["theta"])
    with pytest.raises(FMUCallError, match=r"call initialize\(\) first"):
        io.step([1.0], 0.1)
    fmu.close()
    fmu.close()  # idempotent
    assert fmu.closed
    for call in (lambda: fmu.step(0.1), lambda: fmu.get("theta"), lambda: fmu.initialize()):
        with pytest.raises(FMUCallError, match="the FMU instance is closed"):
            call()


# -- lifecycle ---------------------------------------------------------------------
def _episode(fmu, theta0, voltages):
    fmu.initialize({"theta0": theta0})
    io = fmu.binding(["u"], ["theta", "omega", "power"])
    return np.array([io.step([u], 0.1) for u in voltages])


def test_reset_repeats_an_episode_without_reextracting(twin_fmu):
    voltages = [6.0] * 20 + [-3.0] * 20
    with FMU(twin_fmu) as fmu:
        unzip = fmu._unzip_dir
        first = _episode(fmu, 0.1, voltages)
        assert fmu.time == pytest.approx(4.0)
        other = _episode(fmu, -0.2, voltages)
        again = _episode(fmu, 0.1, voltages)
        assert fmu._unzip_dir == unzip and os.path.isdir(unzip)
        assert fmu.get("theta0") == 0.1
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first, other)
    assert not os.path.exists(unzip)  # the with block deleted the extraction


def test_two_instances_in_one_process_are_independent(twin_fmu):
    with FMU(twin_fmu) as a, FMU(twin_fmu, instance_name="b") as b:
        a.initialize()
        b.initialize()
        ia, ib = a.binding(["u"], ["theta"]), b.binding(["u"], ["theta"])
        for _ in range(20):
            ta, tb = ia.step([6.0], 0.1), ib.step([-6.0], 0.1)
        assert ta[0] > 0.05 and tb[0] == pytest.approx(-ta[0], abs=1e-12)


def test_metadata(twin_fmu, python_fmu, fmi3_fmu):
    with FMU(twin_fmu) as f2, FMU(python_fmu) as py, FMU(fmi3_fmu) as f3:
        assert (f2.fmi_version, f2.model_name, f2.is_fmi3) == ("2.0", "Aero2Pitch", False)
        assert f2.generation_tool.startswith(
            ("aero2-mobo-rl twin.build (hand-written C", "PythonFMU")
        )
        assert py.generation_tool.startswith("PythonFMU")
        assert f2.variables["u"].causality == "input" and f2.variables["theta"].is_real
        assert (f3.fmi_version, f3.model_name, f3.is_fmi3) == ("3.0", "PitchDeg", True)
        assert f3.generation_tool.startswith("PythonFMU3")
    assert validate_fmu(fmi3_fmu) == []


# -- FMI 3.0, another exporter, other names, through a variable map ---------------------
def test_fmi3_fmu_through_its_variable_map_matches_the_builtin_twin(
    fmi3_fmu, twin_fmu, pitchdeg_map
):
    voltages = [8.0] * 15 + [24.0] * 5 + [-5.0] * 20 + [3.0] * 20
    with FMUPlant(fmi3_fmu, pitchdeg_map) as vendor, FMUPlant(twin_fmu) as ours:
        assert vendor.fmu.is_fmi3 and not ours.fmu.is_fmi3
        for params in ({}, {"K_sp": 0.013}):
            a = vendor.reset(theta0=0.3, omega0=-0.1, params=params)
            b = ours.reset(theta0=0.3, omega0=-0.1, params=params)
            assert a.theta == pytest.approx(0.3, abs=1e-12) and a.omega == pytest.approx(
                -0.1, abs=1e-12
            )
            for u in voltages:
                a, b = vendor.step(u), ours.step(u)
                assert a.theta == pytest.approx(b.theta, abs=1e-9)
                assert a.omega == pytest.approx(b.omega, abs=1e-9)
                assert a.power == pytest.approx(b.power, abs=1e-9)  # step means (energy in Wh)
                assert a.power_sampled == pytest.approx(b.power_sampled, abs=1e-12)
                assert a.energy == pytest.approx(b.energy, rel=1e-12)
            # raw FMU values are in the vendor's units: degrees
            assert vendor.fmu.get("pitch_deg") == pytest.approx(math.degrees(b.theta), abs=1e-7)
            assert vendor.fmu.get("steps_taken") == len(voltages)
        assert a.time == pytest.approx(6.0)
        assert vendor.power_available and vendor.supports_initial_state
        assert vendor.power_definition == ours.power_definition == "step_mean"


def test_variable_map_parameter_errors(fmi3_fmu, tmp_path, pitchdeg_map):
    with FMUPlant(fmi3_fmu, pitchdeg_map) as plant:
        with pytest.raises(
            VariableMapError, match=r"plant parameter 'k_f' is not mapped to an FMU variable"
        ):
            plant.reset(params={"k_f": 3e-6})
    no_state = tmp_path / "no_state.toml"
    no_state.write_text(
        '[signals]\ninput = { name = "drive", scale = 24.0 }\n'
        'theta = { name = "pitch_deg", scale = 0.017453292519943295 }\n'
        'omega = { name = "pitch_rate_deg", scale = 0.017453292519943295 }\n'
    )
    with FMUPlant(fmi3_fmu, no_state) as plant:
        assert not plant.supports_initial_state and not plant.power_available
        assert math.isnan(plant.reset().power)
        with pytest.raises(
            VariableMapError, match=r"a non-zero theta0 needs 'theta0' mapped in \[parameters\]"
        ):
            plant.reset(theta0=0.1)


# -- map-driven errors name the map file and its key, and the FMU -------------------------------
_VENDOR_SIGNALS = (
    '[signals]\ninput = "Vin"\ntheta = { name = "pitch_deg", scale = 0.017453292519943295 }\n'
    'omega = "pitch_rate"\ncurrent0 = "I_a"\ncurrent1 = "I_b"\n'
)


@pytest.mark.parametrize(
    ("edit", "error", "key", "text"),
    [
        (
            ("pitch_deg", "pitch_dg"),
            VariableNotFoundError,
            "signals.theta",
            "no variable named 'pitch_dg'",
        ),
        (
            ('input = "Vin"', 'input = "I_a"'),
            VariableKindError,
            "signals.input",
            "has causality 'output', expected input",
        ),
        (
            ('omega = "pitch_rate"', 'omega = "Vin"'),
            VariableKindError,
            "signals.omega",
            "has causality 'input'",
        ),
        (
            ("", '[parameters]\nK_sp = "gravity"\n'),
            VariableNotFoundError,
            "parameters.K_sp",
            "no variable named 'gravity'",
        ),
    ],
)
def test_map_driven_errors_name_the_map_file_the_key_and_the_fmu(
    vendor_fmu, tmp_path, edit, error, key, text
):
    path, _ = vendor_fmu
    vmap = tmp_path / "broken.toml"
    old, new = edit
    vmap.write_text(_VENDOR_SIGNALS.replace(old, new) if old else _VENDOR_SIGNALS + new)
    with pytest.raises(error) as err:
        FMUPlant(path, vmap)
    e = err.value
    assert (e.map_path, e.key, e.fmu) == (vmap, key, "VendorPitch (VendorPitch.fmu)")
    assert text in str(e) and f"(named by {vmap} [{key}])" in str(e)
    assert str(e).startswith("VendorPitch (VendorPitch.fmu): ")


def test_without_a_map_beside_the_fmu_the_error_says_which_file_was_looked_for(
    vendor_fmu, tmp_path
):
    import shutil

    lone = tmp_path / "lone.fmu"
    shutil.copy2(vendor_fmu[0], lone)  # no lone.toml beside it: the built-in names are tried
    with pytest.raises(VariableNotFoundError) as err:
        FMUPlant(lone)
    e = err.value
    assert e.key == "signals.input" and e.name == "u" and e.map_path.name == "aero2pitch.toml"
    assert f"{tmp_path / 'lone.toml'} was looked for" in str(e)
    assert "Available: " in str(e) and "Vin (input)" in str(e)


# -- the binding's direct ctypes calls and their fallback --------------------------------
def _rename_fmpys_function_table(monkeypatch, slave):
    """What a future fmpy that renamed its private ``_functions`` table would look like."""
    import fmpy.fmi1

    def _call(self, fname, *args):  # other instances keep the usual table
        f = (self.__dict__.get("_renamed_functions") or self._functions)[fname]
        res = f(*args)
        if f.restype == ctypes.c_int and res > 1:
            raise fmpy.fmi1.FMICallException(function=fname, status=res)
        return res

    monkeypatch.setattr(fmpy.fmi1._FMU, "_call", _call)
    slave._renamed_functions = slave.__dict__.pop("_functions")


@pytest.mark.parametrize("fmu_fixture", ["twin_fmu", "python_fmu"])
def test_binding_falls_back_to_fmpys_methods_when_its_internals_change(
    request, monkeypatch, fmu_fixture
):
    path = request.getfixturevalue(fmu_fixture)
    voltages = [6.0] * 10 + [-4.0] * 10
    with FMU(path) as fast, FMU(path) as slow:
        _rename_fmpys_function_table(monkeypatch, slow._slave)
        fast_io, slow_io = (f.binding(["u"], ["theta", "omega", "power"]) for f in (fast, slow))
        assert fast_io._set.__name__ == "call"  # the direct ctypes path
        assert slow_io._set == slow._slave.fmi2SetReal  # fmpy's public method
        for f in (fast, slow):
            f.initialize({"theta0": 0.1})
        a = [fast_io.step([u], 0.1) for u in voltages]
        b = [slow_io.step([u], 0.1) for u in voltages]
        assert a == b
        # a failing step is still a typed error with the FMU's status and time
        with pytest.raises(FMUCallError) as err:
            slow_io.step([1.0], 0.0 if fmu_fixture == "python_fmu" else -0.1)
        assert err.value.call == "fmi2DoStep" and err.value.status in (3, 4)
        assert err.value.time == pytest.approx(2.0)


def test_lifecycle_state_holder(twin_fmu):
    fmu = FMU(twin_fmu)
    assert fmu._life.phase == "instantiated" and fmu._life.log_key is not None
    fmu.initialize()
    assert fmu._life.phase == "initialized"
    fmu.close()
    assert fmu._life.phase == "freed" and fmu._life.log_key is None
