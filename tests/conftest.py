"""Fixtures shared by every test package: the built twin FMU, the FMI 3.0 "vendor" FMU and its
map, and the smallest real training config."""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


#: Modules without slow tests that still take a minute or more (``pytest --durations``).
HEAVY_MODULES = ("test_strategies", "test_rl_cli", "test_constrained", "test_reseed")


def pytest_collection_modifyitems(config, items):
    """The modules holding slow tests, and :data:`HEAVY_MODULES`, run first (each module's
    tests stay together, in their order): with ``-n auto`` the long tests then start while
    every worker has work queued, instead of one of them finishing alone at the end."""
    first = {item.module.__name__ for item in items if item.get_closest_marker("slow")}
    first.update(HEAVY_MODULES)
    items.sort(key=lambda item: item.module.__name__ not in first)


TWIN_DATA = ROOT / "tests" / "twin" / "data"

#: The smallest real training (``records.TrainConfig`` fields): 2 PPO iterations of
#: 2 x 64 steps, one epoch, no progress output. Use it through the ``tiny_train`` fixture.
TINY_TRAIN: dict[str, Any] = {
    "total_timesteps": 256,
    "n_envs": 2,
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 1,
    "progress": "none",
}


_FMPY_LOGGER: list[Any] = []  # the never-freed logger :func:`_fmpy_logger_proxy` points at


@pytest.fixture(autouse=True)
def _fmpy_logger_proxy():
    """After each test, fmpy's shared logger proxy forwards to a logger that is never freed.

    The proxy keeps one function pointer, set by the last callbacks struct registered with it
    (``fmpy.simulate_fmu(logger=...)``, ``fmpy.instantiate_fmu``, tests of twin.fmu_log); once
    that struct's logger is freed, an FMU instantiated with fmpy's default callbacks calls freed
    memory at its first message and the xdist worker dies in some later test. The project's
    own code never uses that route (twin.fmu_log); this keeps one test's registration from
    breaking another's fmpy calls.
    """
    yield
    if "fmpy.logging" not in sys.modules:
        return
    import ctypes

    from fmpy.fmi1 import printLogMessage
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    if not _FMPY_LOGGER:
        _FMPY_LOGGER.append(fmi2CallbackLoggerTYPE(printLogMessage))
    again = fmi2CallbackFunctions()  # the proxy rewrites its logger field; a new one each time
    again.logger = _FMPY_LOGGER[0]
    addLoggerProxy(ctypes.byref(again))


@pytest.fixture(scope="session", autouse=True)
def _sb3_log_dir(tmp_path_factory):
    """SB3 logs of models that a test trains without a logger go to one session temp folder:
    without ``SB3_LOGDIR`` every ``learn`` makes a new ``SB3-<time>`` folder in the system temp."""
    old = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3"))
    yield
    if old is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = old


#: The acquisition settings of the tests' MOBO sweeps (``$AERO2_BO_OPTIMIZER``, read by
#: ``mobo.strategies.bo_optimizer``): lighter than the default (8 restarts, 256 raw samples,
#: BoTorch's 10000 burn-in steps in the simplex and 128 MC samples), which most of a fake
#: sweep's time went to. Tests comparing suggestions with values recorded under the default
#: unset it; set ``AERO2_BO_OPTIMIZER=""`` to run every test with the default.
TEST_BO_OPTIMIZER = "num_restarts=2,raw_samples=32,n_burnin=500,mc_samples=32"


@pytest.fixture(scope="session", autouse=True)
def _light_bo_optimizer():
    """``$AERO2_BO_OPTIMIZER`` = :data:`TEST_BO_OPTIMIZER` unless set: for the sweeps run in
    the test process and in the subprocesses it starts."""
    old = os.environ.get("AERO2_BO_OPTIMIZER")
    if old is None:
        os.environ["AERO2_BO_OPTIMIZER"] = TEST_BO_OPTIMIZER
    yield
    if old is None:
        os.environ.pop("AERO2_BO_OPTIMIZER", None)


@pytest.fixture
def tiny_train() -> dict[str, Any]:
    """A fresh copy of :data:`TINY_TRAIN`, the smallest real training."""
    return dict(TINY_TRAIN)


@pytest.fixture(scope="session")
def tiny_train_shared() -> Mapping[str, Any]:
    """:data:`TINY_TRAIN`, read-only, for module- and session-scoped fixtures."""
    return MappingProxyType(TINY_TRAIN)


@pytest.fixture(scope="session")
def twin_fmu(tmp_path_factory) -> Path:
    """The built-in twin FMU as a user gets it (the C exporter where a compiler is found, else
    pythonfmu), built into a temp folder. Tests of one exporter build it explicitly."""
    from twin.build import build_fmu

    return build_fmu(tmp_path_factory.mktemp("fmu"), exporter="auto").path


def _build_slave(builder: Any, script: Path, project_files: list[Path], out: Path) -> Path:
    """``builder.build_FMU(script, dest=out, project_files=...)`` (pythonfmu or pythonfmu3),
    then the modules and the ``sys.path`` entry the builder's import of the script left behind
    removed, so the test process imports none of the FMU's code (its copies of the plant)."""
    src = script.parent
    try:
        return Path(builder.build_FMU(script, dest=out, project_files=project_files))
    finally:
        names = {script.stem} | {p.stem for p in project_files}
        for mod in [m for m in sys.modules if m.split(".")[0] in names]:
            sys.modules.pop(mod, None)
        while str(src) in sys.path:
            sys.path.remove(str(src))


@pytest.fixture(scope="session")
def fmi3_fmu(tmp_path_factory) -> Path:
    """``PitchDeg.fmu``: FMI 3.0 co-simulation built by pythonfmu3 (another exporter).

    Same physics as the built-in twin (a copy of ``twin/plant.py`` under
    another module name), other variable names and units; see
    ``tests/twin/data/pitchdeg_fmi3_slave.py`` and its map ``pitchdeg.toml``.
    """
    from pythonfmu3 import FmuBuilder

    src = tmp_path_factory.mktemp("fmi3_src")
    shutil.copy2(TWIN_DATA / "pitchdeg_fmi3_slave.py", src / "pitchdeg_fmi3_slave.py")
    shutil.copy2(ROOT / "twin" / "plant.py", src / "pitchdeg_plant.py")
    script, plant = src / "pitchdeg_fmi3_slave.py", src / "pitchdeg_plant.py"
    return _build_slave(FmuBuilder, script, [plant], tmp_path_factory.mktemp("fmi3"))


@pytest.fixture(scope="session")
def pitchdeg_map() -> Path:
    """The variable map (TOML) of :func:`fmi3_fmu`."""
    return TWIN_DATA / "pitchdeg.toml"


VENDOR_MAP = """\
[signals]
input = "Vin"
theta = { name = "pitch_deg", scale = 0.017453292519943295 }
omega = "pitch_rate"
current0 = "I_a"
current1 = "I_b"

[parameters]
theta0 = "phi_init"
omega0 = "rate_init"
K_sp = "gravity_k"
"""


@pytest.fixture(scope="session")
def vendor_fmu(tmp_path_factory) -> tuple[str, str]:
    """``VendorPitch.fmu``: a pythonfmu FMI 2.0 FMU as a vendor would export it (no
    InitialUnknowns; pitch in degrees, currents, no power; see ``data/vendor_pitch_slave.py``),
    and its map ``VendorPitch.toml`` beside it."""
    from pythonfmu import FmuBuilder

    src = tmp_path_factory.mktemp("vendor_src")
    shutil.copy2(TWIN_DATA / "vendor_pitch_slave.py", src / "vendor_pitch_slave.py")
    shutil.copy2(ROOT / "twin" / "plant.py", src / "vendor_pitch_plant.py")
    script, plant = src / "vendor_pitch_slave.py", src / "vendor_pitch_plant.py"
    fmu = _build_slave(FmuBuilder, script, [plant], tmp_path_factory.mktemp("vendor"))
    vmap = Path(fmu).with_suffix(".toml")
    vmap.write_text(VENDOR_MAP)
    return str(fmu), str(vmap)


@pytest.fixture(scope="session")
def vendor_fmu_2dof(tmp_path_factory) -> tuple[Path, Path]:
    """``VendorPitchYaw.fmu``: a pythonfmu FMI 2.0 FMU of the 2-DoF plant as a vendor would
    export it (degrees, rpm, currents and no power, its own names; see
    ``data/vendor_pitchyaw_slave.py``, which ships copies of twin/plant.py and
    twin/plant_2dof.py), and its map ``VendorPitchYaw.toml`` beside it (a copy of
    ``data/vendor_pitchyaw.toml``)."""
    from pythonfmu import FmuBuilder

    src = tmp_path_factory.mktemp("vendor2_src")
    shutil.copy2(TWIN_DATA / "vendor_pitchyaw_slave.py", src / "vendor_pitchyaw_slave.py")
    physics = src / "vendor_pitchyaw_physics"
    physics.mkdir()
    (physics / "__init__.py").write_text("")
    for name in ("plant.py", "plant_2dof.py"):  # plant_2dof imports .plant: a package keeps it
        shutil.copy2(ROOT / "twin" / name, physics / name)
    fmu = _build_slave(
        FmuBuilder, src / "vendor_pitchyaw_slave.py", [physics], tmp_path_factory.mktemp("vendor2")
    )
    vmap = fmu.with_suffix(".toml")
    shutil.copy2(TWIN_DATA / "vendor_pitchyaw.toml", vmap)
    return fmu, vmap
