"""A vendor 2-DoF FMU swapped in through a variable map (issue 35): ``VendorPitchYaw.fmu``, a
pythonfmu FMI 2.0 slave of its own (``data/vendor_pitchyaw_slave.py``: degrees, deg/s, rpm,
currents, no power, its own parameter names), read through ``data/vendor_pitchyaw.toml``.

The reference is the built-in C FMU ``Aero2PitchYaw.fmu``. Both step the same physics (the
vendor ships copies of twin/plant.py and twin/plant_2dof.py, which the C FMU restates to the
bit), so what can differ is the rounding of the unit conversions (deg -> rad, rpm -> rad/s, a
division and a multiplication each, relative 1e-16) and of the power's sum: measured at most
7e-15 rad, 4e-13 W and 1e-13 V over the episodes below (2026-12-25). The tolerances, 1e-12 rad
and 1e-9 W, leave two orders of margin and are far below what a wrong scale, sign or variable
gives: degrees read as radians are off by a factor 57, a scale off by 4e-7 relative already
fails, a current swapped for the other rotor's changes the power by watts.

The vendor FMU has no energy output, so the env's power is ``|u0 i0| + |u1 i1|`` at each step's
end (``power_definition == "sampled"``); it is compared with the built-in FMU's sampled
``power`` output, not with that env's step-mean power (from ``energy``), which differs.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from twin.build import build_fmu, find_c_compiler
from twin.env_2dof import Aero2PitchYawEnv
from twin.errors import VariableMapError, VariableNotFoundError
from twin.lqr_2dof import PitchYawLQI
from twin.simulator_2dof import PitchYawFMUPlant

pytestmark = pytest.mark.skipif(find_c_compiler() is None, reason="no C compiler found")

ANGLE_TOL = 1e-12  # rad
POWER_TOL = 1e-9  # W


@pytest.fixture(scope="module")
def fmu_2dof(tmp_path_factory):
    return build_fmu(tmp_path_factory.mktemp("fmu2dof"), exporter="c", plant="aero2-2dof").path


def open_loop_volts(n: int = 300) -> np.ndarray:
    """A fixed voltage sequence [V] of ``n`` steps: steps of both rotors, a sine on the yaw
    rotor, and a stretch at the ±24 V limit (saturated currents)."""
    t = np.arange(n) * 0.1
    u0 = np.where(t < 10, 8.0, np.where(t < 20, -6.0, 24.0 * np.sign(np.sin(0.7 * t))))
    u1 = np.where(t < 5, 0.0, 12.0 * np.sin(0.4 * t)) + np.where(t > 25, -30.0, 0.0)
    return np.column_stack([u0, np.clip(u1, -24.0, 24.0)])


def _episode(env: Aero2PitchYawEnv, volts: np.ndarray) -> np.ndarray:
    """Rows of (theta, psi, the env's power, the plant's sampled power, w0, w1) per step."""
    env.reset(seed=4)
    p, rows = env._plant, []
    for u in volts:
        _, _, _, _, info = env.step((u / 24.0).astype(np.float32))
        rows.append((p.theta, p.psi, info["power_w"], p.power, p.w0, p.w1))
    env.close()
    return np.array(rows)


def _lqi_flight(env: Aero2PitchYawEnv) -> np.ndarray:
    """The 80 s validation flight under the LQI: rows as :func:`_episode`'s plus both volts."""
    ctrl = PitchYawLQI(env.plant_params, 0.1)
    env.reset(seed=0)
    th_ref, ps_ref = env.references_rad
    p, rows = env._plant, []
    for k in range(len(th_ref)):
        u = ctrl(p.theta_measured, p.omega, p.psi_measured, p.r, th_ref[k], ps_ref[k])
        _, _, _, _, info = env.step(np.array(u) / 24.0)
        rows.append((p.theta, p.psi, info["power_w"], p.power, p.w0, p.w1, *u))
    env.close()
    return np.array(rows)


def _assert_same_flight(vendor: np.ndarray, ours: np.ndarray) -> None:
    np.testing.assert_allclose(vendor[:, :2], ours[:, :2], rtol=0, atol=ANGLE_TOL)
    np.testing.assert_allclose(vendor[:, 2], ours[:, 3], rtol=0, atol=POWER_TOL)  # sampled
    np.testing.assert_allclose(vendor[:, 4:6], ours[:, 4:6], rtol=1e-12, atol=1e-9)  # rpm
    assert np.abs(vendor[:, 2] - ours[:, 2]).max() > 0.1  # not the built-in env's step mean


def test_the_env_on_the_vendor_fmu_passes_gymnasiums_checker(vendor_fmu_2dof):
    from gymnasium.utils.env_checker import check_env

    fmu, vmap = vendor_fmu_2dof
    env = Aero2PitchYawEnv(fmu=str(fmu), episode_seconds=10.0)
    assert env.backend == "fmu" and env._plant.vmap.source == vmap  # the map beside the FMU
    assert env._plant.fmu.model_name == "VendorPitchYaw"
    assert env.power_definition == env._plant.power_definition == "sampled"
    check_env(env, skip_render_check=True)
    env.close()


def test_an_open_loop_voltage_sequence_gives_the_built_in_fmus_pitch_yaw_and_power(
    vendor_fmu_2dof, fmu_2dof
):
    fmu, _ = vendor_fmu_2dof
    volts = open_loop_volts()
    # a non-zero initial pitch (theta0 in degrees) and renamed parameters
    kw = dict(episode_seconds=30.0, params={"K_sp": 0.011, "k_f1": 7.5e-6}, init_theta_deg=25.0)
    vendor = _episode(Aero2PitchYawEnv(fmu=str(fmu), **kw), volts)
    env = Aero2PitchYawEnv(fmu=str(fmu_2dof), **kw)
    assert env.power_definition == "step_mean"  # the built-in FMU's energy
    ours = _episode(env, volts)
    _assert_same_flight(vendor, ours)
    assert np.degrees(np.ptp(ours[:, 0])) > 30 and np.degrees(np.ptp(ours[:, 1])) > 90
    assert ours[:, 3].max() > 50.0  # the ±24 V stretch: saturated currents
    default = _episode(Aero2PitchYawEnv(fmu=str(fmu_2dof), episode_seconds=30.0), volts)
    assert np.abs(default[:, 0] - ours[:, 0]).max() > 0.01  # the parameters did reach the FMU


def test_the_lqi_flies_the_vendor_fmu_as_the_built_in_one(vendor_fmu_2dof, fmu_2dof):
    fmu, _ = vendor_fmu_2dof
    kw = dict(reference="validation", episode_seconds=80.0)
    vendor = _lqi_flight(Aero2PitchYawEnv(fmu=str(fmu), **kw))
    ours = _lqi_flight(Aero2PitchYawEnv(fmu=str(fmu_2dof), **kw))
    assert vendor.shape == (800, 8)
    _assert_same_flight(vendor, ours)
    np.testing.assert_allclose(vendor[:, 6:], ours[:, 6:], rtol=0, atol=1e-9)  # the volts [V]
    assert vendor[:, 2].mean() == pytest.approx(ours[:, 3].mean(), abs=POWER_TOL)


def _bad_map(vendor_fmu_2dof, tmp_path, old: str, new: str):
    _, vmap = vendor_fmu_2dof
    bad = tmp_path / "bad.toml"
    text = vmap.read_text()
    assert text.count(old) == 1
    bad.write_text(text.replace(old, new))
    return bad


def test_a_map_missing_a_required_name_is_one_line_naming_the_file_and_role(
    vendor_fmu_2dof, tmp_path
):
    fmu, _ = vendor_fmu_2dof
    bad = _bad_map(
        vendor_fmu_2dof, tmp_path, 'psi = { name = "yaw_deg"', '# psi = { name = "yaw_deg"'
    )
    with pytest.raises(VariableMapError) as exc:
        Aero2PitchYawEnv(fmu=str(fmu), variable_map=str(bad))
    assert str(exc.value) == f"{bad} [signals.psi]: required signal 'psi' is missing"


def test_a_wrong_variable_name_is_one_line_naming_the_file_and_the_variable(
    vendor_fmu_2dof, tmp_path
):
    fmu, _ = vendor_fmu_2dof
    bad = _bad_map(vendor_fmu_2dof, tmp_path, '"Iy"', '"I_yaw"')
    with pytest.raises(VariableNotFoundError) as exc:
        PitchYawFMUPlant(fmu, bad)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(
        "VendorPitchYaw (VendorPitchYaw.fmu): no variable named 'I_yaw'"
    )
    assert f"(named by {bad} [signals.current1])" in msg and "Iy (output)" in msg


@pytest.mark.parametrize(
    ("old", "new", "said"),
    [
        ('r = { name = "yaw_rate_dps"', '# r = { name = "yaw_rate_dps"', "[signals.r]: required"),
        ('"Vy"', '"V_yaw"', "no variable named 'V_yaw' (named by {bad} [signals.input1])"),
    ],
)
def test_the_command_refuses_a_bad_map_in_one_line(
    vendor_fmu_2dof, tmp_path, capsys, old, new, said
):
    from twin.cli import main

    fmu, _ = vendor_fmu_2dof
    bad = _bad_map(vendor_fmu_2dof, tmp_path, old, new)
    out = tmp_path / "run"
    argv = ["run", "--plant", "aero2-2dof", "--fmu", str(fmu), "--map", str(bad), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and str(bad) in err
    assert said.format(bad=bad) in err
    assert not out.exists()


def test_twin_run_flies_the_vendor_fmu_and_writes_its_summary(
    vendor_fmu_2dof, fmu_2dof, tmp_path, capsys
):
    from twin.cli import main

    fmu, vmap = vendor_fmu_2dof
    runs = {}
    for name, path in (("vendor", fmu), ("ours", fmu_2dof)):
        out = tmp_path / name
        assert main(["run", "--plant", "aero2-2dof", "--fmu", str(path), "--out", str(out)]) == 0
        runs[name] = json.loads((out / "summary.json").read_text())
    stdout = capsys.readouterr().out
    assert "(sampled)" in stdout and "(step_mean)" in stdout
    s, ours = runs["vendor"], runs["ours"]
    assert s["plant"] == "aero2-2dof" and s["backend"] == "fmu" and s["exporter"] == "external"
    assert s["model_name"] == "VendorPitchYaw" and s["fmi_version"] == "2.0"
    assert s["generation_tool"].startswith("PythonFMU")
    assert s["variable_map"] == str(vmap) and s["power_definition"] == "sampled"
    assert s["steps"] == 800 and any("InitialUnknowns" in p for p in s["fmpy_validation"])
    for axis in ("pitch", "yaw"):
        assert s["mean_abs_error_deg"][axis] == pytest.approx(
            ours["mean_abs_error_deg"][axis], abs=1e-9
        )
    trace = np.loadtxt(tmp_path / "vendor" / "trace.csv", delimiter=",", skiprows=1)
    assert s["mean_power_w"] == pytest.approx(trace[:, 7].mean(), rel=1e-6)
    # the sampled power is below the step mean on this flight (the currents fall within a step)
    assert 0.5 * ours["mean_power_w"] < s["mean_power_w"] < ours["mean_power_w"]


@pytest.mark.slow
def test_rl_train_on_the_vendor_fmu_writes_a_valid_record(vendor_fmu_2dof, tmp_path, tiny_train):
    from records import TrialRequest, read_result, write_request
    from records.io import sha256_file
    from rl.cli import main
    from twin.references_2dof import held_out_sha256_2dof

    fmu, vmap = vendor_fmu_2dof
    d = tmp_path / "t"
    weights = {"pitch": 0.5, "yaw": 0.3, "energy": 0.2}
    req = TrialRequest(
        trial_id="v", alpha=0.2, seed=0, plant="aero2-2dof", weights=weights, fmu=str(fmu),
        train=tiny_train,
    )  # fmt: skip
    write_request(d, req)
    assert main(["train", str(d), "--progress", "none"]) == 0
    result = read_result(d)
    assert result.status == "completed", result.error
    assert result.plant == "aero2-2dof" and result.training_steps == 256
    assert result.fmu_sha256 == sha256_file(fmu) and result.scored_on.fmu_sha256 == sha256_file(fmu)
    assert result.variable_map == str(vmap.resolve())
    assert result.variable_map_sha256 == sha256_file(vmap)
    assert result.power_definition == result.scored_on.power_definition == "sampled"
    assert (
        result.test.reference_sha256 == held_out_sha256_2dof() and len(result.test.episodes) == 16
    )
    o = result.objectives
    for v in (o.pitch_error_deg, o.yaw_error_deg, o.power_w):
        assert np.isfinite(v) and v >= 0
