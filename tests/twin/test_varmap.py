"""Variable maps: parsing, defaults, and errors that name the file and the key."""

from __future__ import annotations

import math

import pytest

from twin.errors import VariableMapError
from twin.fmu import FMU
from twin.plant import PARAMETER_DOC
from twin.varmap import DEFAULT_MAP_PATH, Signal, VariableMap, map_path_for


def _write(tmp_path, text, name="m.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_default_map_names_the_builtin_fmu_variables(twin_fmu):
    m = VariableMap.default()
    assert m.source == DEFAULT_MAP_PATH
    assert (m.input, m.theta, m.omega, m.power) == (
        Signal("u"),
        Signal("theta"),
        Signal("omega"),
        Signal("power"),
    )
    assert m.has_power and m.has_currents and m.energy == Signal("energy")
    assert m.has_speeds and (m.speed0, m.speed1) == (Signal("w0"), Signal("w1"))
    assert m.power_definition == "step_mean" and m.has_sampled_power
    assert set(m.parameters) == set(PARAMETER_DOC) | {"theta0", "omega0"}
    with FMU(twin_fmu) as fmu:  # every mapped name exists with the right causality
        for s in (m.input, m.theta, m.omega, m.power, m.energy, m.current0, m.current1, m.speed0):
            fmu.require(s.name, ("input", "output"))
        for name in m.parameters.values():
            fmu.require(name, ("parameter",))


def test_names_and_scales(tmp_path, pitchdeg_map):
    m = VariableMap.from_toml(pitchdeg_map)
    assert m.input == Signal("drive", 24.0)
    assert m.theta.name == "pitch_deg" and m.theta.scale == pytest.approx(math.pi / 180, rel=1e-15)
    assert m.power == Signal("P_el") and m.current0 is None and not m.has_currents
    assert m.energy == Signal("E_el_Wh", 3600.0) and m.power_definition == "step_mean"
    assert m.parameters == {"theta0": "pitch0_deg", "omega0": "rate0_deg", "K_sp": "stiffness"}
    minimal = VariableMap.from_toml(
        _write(tmp_path, '[signals]\ninput="a"\ntheta="b"\nomega="c"\n')
    )
    assert minimal.power is None and not minimal.has_power and minimal.parameters == {}


def test_power_kinds_and_the_definition_they_give(tmp_path):
    base = '[signals]\ninput="a"\ntheta="b"\nomega="c"\n'
    cases = [
        ("", None),
        ('current0="i0"\n', None),  # one current is not enough
        ('current0="i0"\ncurrent1="i1"\n', "sampled"),
        ('power="P"\n', "sampled"),
        ('power={name="P", kind="sampled"}\n', "sampled"),
        ('power={name="P", kind="mean", scale=1000.0}\n', "step_mean"),
        ('energy={name="E", scale=3600.0}\n', "step_mean"),
        ('power="P"\nenergy="E"\n', "step_mean"),
    ]
    for k, (extra, definition) in enumerate(cases):
        m = VariableMap.from_toml(_write(tmp_path, base + extra, f"m{k}.toml"))
        assert m.power_definition == definition, extra
    m = VariableMap.from_toml(
        _write(tmp_path, base + 'power={name="P", kind="mean", scale=1000.0}\n', "kw.toml")
    )
    assert m.power == Signal("P", 1000.0, "mean") and not m.has_sampled_power


def test_map_beside_an_fmu(tmp_path):
    fmu = tmp_path / "vendor.fmu"
    fmu.write_bytes(b"")
    assert map_path_for(fmu) is None
    beside = _write(tmp_path, "", "vendor.toml")
    assert map_path_for(fmu) == beside


@pytest.mark.parametrize(
    "text, key, message",
    [
        (
            '[signals]\ntheta="b"\nomega="c"\n',
            "signals.input",
            "required signal 'input' is missing",
        ),
        ('[signal]\ninput="a"\n', None, "unknown section(s) ['signal']"),
        ("[parameters]\n", "signals", "missing [signals] table"),
        (
            '[signals]\ninput="a"\ntheta="b"\nomega="c"\nvoltage="d"\n',
            "signals",
            "unknown signal(s) ['voltage']",
        ),
        (
            '[signals]\ninput="a"\ntheta={name="b", scale=0}\nomega="c"\n',
            "signals.theta",
            "finite non-zero number, got 0",
        ),
        (
            '[signals]\ninput="a"\ntheta={name="b", scale=true}\nomega="c"\n',
            "signals.theta",
            "finite non-zero",
        ),
        (
            '[signals]\ninput="a"\ntheta={name="b", scale="2"}\nomega="c"\n',
            "signals.theta",
            "finite non-zero",
        ),
        (
            '[signals]\ninput="a"\ntheta={scale=2.0}\nomega="c"\n',
            "signals.theta",
            "must be a name or",
        ),
        (
            '[signals]\ninput="a"\ntheta={name="b", unit="deg"}\nomega="c"\n',
            "signals.theta",
            "must be a name or",
        ),
        ('[signals]\ninput=3\ntheta="b"\nomega="c"\n', "signals.input", "must be a name or"),
        (
            '[signals]\ninput="a"\ntheta="b"\nomega="c"\npower={name="P", kind="average"}\n',
            "signals.power",
            "kind must be one of 'sampled', 'mean'",
        ),
        (
            '[signals]\ninput="a"\ntheta={name="b", kind="mean"}\nomega="c"\n',
            "signals.theta",
            "must be a name or",
        ),
        ('[signals]\ninput=""\ntheta="b"\nomega="c"\n', "signals.input", "non-empty string"),
        (
            '[signals]\ninput="a"\ntheta="b"\nomega="c"\n[parameters]\nmass="m"\n',
            "parameters.mass",
            "unknown plant parameter 'mass'",
        ),
        (
            '[signals]\ninput="a"\ntheta="b"\nomega="c"\n[parameters]\nK_sp=1.0\n',
            "parameters.K_sp",
            "must be an FMU variable name",
        ),
    ],
)
def test_malformed_maps_name_file_and_key(tmp_path, text, key, message):
    path = _write(tmp_path, text)
    with pytest.raises(VariableMapError) as err:
        VariableMap.from_toml(path)
    assert err.value.path == path and err.value.key == key
    assert message in str(err.value) and str(path) in str(err.value)


def test_missing_or_invalid_toml(tmp_path):
    with pytest.raises(VariableMapError, match="file not found"):
        VariableMap.from_toml(tmp_path / "none.toml")
    with pytest.raises(VariableMapError, match="not valid TOML"):
        VariableMap.from_toml(_write(tmp_path, "[signals\ninput = "))


def test_rotor_speeds_both_or_none(tmp_path):
    base = '[signals]\ninput="a"\ntheta="b"\nomega="c"\n'
    both = VariableMap.from_toml(
        _write(tmp_path, base + 'speed0={name="n0", scale=0.10471975511965977}\nspeed1="n1"\n')
    )
    assert both.has_speeds and both.speed0 == Signal("n0", 0.10471975511965977)  # rpm -> rad/s
    one = VariableMap.from_toml(_write(tmp_path, base + 'speed0="n0"\n', "one.toml"))
    assert (
        not one.has_speeds
        and not VariableMap.from_toml(_write(tmp_path, base, "no.toml")).has_speeds
    )


def test_the_plant_reads_the_rotor_speeds_only_when_asked(twin_fmu):
    from twin.simulator import FMUPlant, PythonPlant

    with FMUPlant(twin_fmu) as fp, FMUPlant(twin_fmu, speeds=False) as lean:
        py = PythonPlant()
        assert fp.speeds_available and not lean.speeds_available
        fp.reset(), lean.reset(), py.reset()
        for u in (12.0, -24.0, 3.0):
            a, b, c = fp.step(u), lean.step(u), py.step(u)
            assert a == c and a.w0 == -a.w1 != 0.0  # the Python plant's; mirrored rotors
            assert math.isnan(b.w0) and math.isnan(b.w1) and b._replace(w0=a.w0, w1=a.w1) == a
