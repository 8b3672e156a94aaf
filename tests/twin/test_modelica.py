"""The Modelica source and the fallback FMU agree (rumoca simulates the ``.mo``).

rumoca 0.10 cannot take time-varying inputs, so each comparison is a step
response: ``model T Aero2Pitch p(u = U); end T;`` from rest, against the FMU
held at ``u = U``. rumoca integrates with its implicit solver (rtol 1e-8), the
FMU with fixed-step RK4 at 10 ms: both are within 1e-5 rad of each other on
20 s (measured: 4e-8 rad at 4 V, 3e-5 rad relative error after the beam has
flipped over at 18 V).
"""

from __future__ import annotations

import numpy as np
import pytest

rumoca = pytest.importorskip("rumoca")

from twin.exporters.openmodelica import modelica_source  # noqa: E402
from twin.fmu import FMU  # noqa: E402
from twin.plant import PARAMETER_DOC, Aero2Params  # noqa: E402

SOURCE = modelica_source()  # what the openmodelica exporter hands omc
ABS_TOL = 1e-5  # rad
REL_TOL = 1e-5  # of |theta|, for the runs that flip the beam over the top


def _rumoca_theta(
    u: float,
    horizon: float,
    dt: float,
    params: dict[str, float] | None = None,
    signal: str = "theta",
) -> np.ndarray:
    src = SOURCE + f"\nmodel T\n  Aero2Pitch p(u = {u!r});\nend T;\n"
    model = rumoca.Session().loads(src, model="T", filename="T.mo")
    res = model.simulate(
        (0.0, horizon),
        dt=dt,
        config=rumoca.SimConfig(rtol=1e-8, atol=1e-10),
        params={f"p.{k}": v for k, v in (params or {}).items()} or None,
    )
    data = res.to_dict()["data"]
    assert len(data[f"p.{signal}"]) == int(round(horizon / dt)) + 1
    return np.asarray(data[f"p.{signal}"])


def _fmu_theta(
    fmu_path,
    u: float,
    horizon: float,
    dt: float,
    params: dict[str, float] | None = None,
    signal: str = "theta",
) -> np.ndarray:
    with FMU(fmu_path) as fmu:
        fmu.initialize({"u": u, **(params or {})})  # the input's value from t = 0, as in T
        io = fmu.binding(["u"], [signal])
        return np.array(
            [io.read()[0]] + [io.step([u], dt)[0] for _ in range(int(round(horizon / dt)))]
        )


def test_source_validates_and_declares_the_plant_parameters():
    assert rumoca.validate_source(SOURCE) == []
    model = rumoca.Session().loads(SOURCE, model="Aero2Pitch", filename="Aero2Pitch.mo")
    assert list(model.inputs.names) == ["u"]
    assert {"power", "i0", "i1"} <= set(model.outputs.names)
    assert {"theta", "omega", "energy"} <= set(model.states.names)  # outputs that are states
    declared = {p.name: p.value for p in model.parameters}
    defaults = Aero2Params().as_dict()
    for name in PARAMETER_DOC:  # same names and defaults as twin/plant.py
        assert declared[name] == pytest.approx(defaults[name], rel=1e-12), name
    assert declared["theta0"] == 0.0 and declared["omega0"] == 0.0


@pytest.mark.parametrize("u", [3.0, 6.0, 8.0, -7.0])
def test_step_responses_agree(u, twin_fmu):
    horizon, dt = 20.0, 0.1
    mo = _rumoca_theta(u, horizon, dt)
    fmu = _fmu_theta(twin_fmu, u, horizon, dt)
    np.testing.assert_allclose(fmu, mo, rtol=0, atol=ABS_TOL)
    assert np.max(np.abs(mo)) > 0.02  # the beam moved: the comparison means something


def test_full_voltage_step_agrees_through_the_current_limit(twin_fmu):
    """18 V saturates the current for the first ~60 ms and flips the beam over the top.

    Fixed-step RK4 loses its order where the current limit kinks the right-hand
    side: at the default 10 ms inner step the FMU is within 5e-4 (relative) of
    rumoca (measured 2.5e-4 against scipy's DOP853 at rtol 1e-12, rumoca 1e-7);
    at a 1 ms inner step, settable at instantiation, within 1e-5 again.
    """
    horizon, dt = 10.0, 0.1
    mo = _rumoca_theta(18.0, horizon, dt)
    assert mo[-1] > np.pi
    coarse = _fmu_theta(twin_fmu, 18.0, horizon, dt)
    np.testing.assert_allclose(coarse, mo, rtol=5e-4, atol=ABS_TOL)
    fine = _fmu_theta(twin_fmu, 18.0, horizon, dt, {"inner_step": 0.001})
    np.testing.assert_allclose(fine, mo, rtol=REL_TOL, atol=ABS_TOL)
    assert np.max(np.abs(fine - mo)) < np.max(np.abs(coarse - mo)) / 10


def test_parameters_set_at_instantiation_agree(twin_fmu):
    params = {"K_sp": 0.0130, "D_p": 0.00172}  # plant.md's alternative identified set
    mo = _rumoca_theta(6.0, 20.0, 0.1, params)
    fmu = _fmu_theta(twin_fmu, 6.0, 20.0, 0.1, params)
    np.testing.assert_allclose(fmu, mo, rtol=0, atol=ABS_TOL)
    assert not np.allclose(mo, _rumoca_theta(6.0, 20.0, 0.1), atol=1e-2)  # the params took effect


@pytest.mark.parametrize("u", [6.0, -9.0])
def test_energy_and_power_agree(u, twin_fmu):
    """The energy output (der(energy) = power in the .mo, a fifth RK4 state in the FMU) and the
    sampled power, including t = 0, where both see the input's value."""
    horizon, dt = 5.0, 0.1
    for signal in ("energy", "power"):
        mo = _rumoca_theta(u, horizon, dt, signal=signal)
        fmu = _fmu_theta(twin_fmu, u, horizon, dt, signal=signal)
        np.testing.assert_allclose(fmu, mo, rtol=1e-6, atol=1e-9, err_msg=signal)
    assert mo[0] == pytest.approx(2 * u * u / 8.4)  # P(0) with the rotors at rest: 2 u^2 / R_m
    assert _rumoca_theta(u, horizon, dt, signal="energy")[-1] > 10.0


def test_energy_through_the_current_limit_agrees(twin_fmu):
    horizon, dt = 2.0, 0.1
    mo = _rumoca_theta(24.0, horizon, dt, signal="energy")
    fine = _fmu_theta(twin_fmu, 24.0, horizon, dt, {"inner_step": 0.001}, signal="energy")
    np.testing.assert_allclose(fine, mo, rtol=1e-5, atol=1e-9)
