"""FMU log messages: each instance's message reaches its own error, and no message calls freed memory.

Every scenario runs in a subprocess: a log callback into freed memory kills
the process (SIGSEGV / SIGILL), which must fail the test rather than end pytest.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# A rejected spring constant: the C FMU answers fmi2Error, pythonfmu fmi2Fatal, both with this text.
REASON = "K_sp must be a finite positive number, got -1.0"

_PRELUDE = r"""
import gc, sys
from twin.errors import FMUCallError
from twin.simulator import FMUPlant

def fail(plant):
    try:
        plant.reset(params={"K_sp": -1.0})
    except FMUCallError as exc:
        return str(exc).replace("\n", " ")
    return "no error"
"""


def _run(code: str, fmu: Path) -> subprocess.CompletedProcess:
    script = _PRELUDE + textwrap.dedent(code)
    return subprocess.run(
        [sys.executable, "-c", script, str(fmu)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def _ok(proc: subprocess.CompletedProcess) -> list[str]:
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout.splitlines()


@pytest.fixture(params=["c", "pythonfmu"])
def fmu_of_each_exporter(request, python_fmu) -> Path:
    return request.getfixturevalue("c_fmu") if request.param == "c" else python_fmu


def test_message_after_the_newest_instance_is_freed(fmu_of_each_exporter):
    """The reproduction of the crash: two plants, the newer closed and collected, then the older
    one logs an error. The process lives, and the error carries the FMU's reason."""
    out = _ok(
        _run(
            """
            a, b = FMUPlant(sys.argv[1]), FMUPlant(sys.argv[1])
            a.reset(); b.reset()
            b.close(); del b; gc.collect()
            print(fail(a))
            """,
            fmu_of_each_exporter,
        )
    )
    assert REASON in out[-1] and "fmi2ExitInitializationMode failed" in out[-1]


def test_each_of_four_instances_gets_its_own_reason(fmu_of_each_exporter):
    """As in a 4-env trial: the failing instance's error names the reason; the other
    instances did not collect it (their next, different failure does not repeat it)."""
    out = _ok(
        _run(
            """
            plants = [FMUPlant(sys.argv[1]) for _ in range(4)]
            for p in plants:
                p.reset()
            print(fail(plants[1]))
            for p in (plants[0], plants[2], plants[3]):
                p.fmu._check_alive("x")
                print(repr(p.fmu._sink.drain()))
                p.step(1.0)
            """,
            fmu_of_each_exporter,
        )
    )
    assert REASON in out[0]
    assert out[1:] == ["''", "''", "''"]


def test_a_foreign_logger_registered_with_fmpys_proxy_changes_nothing(c_fmu):
    """Other code registering (and freeing) its own logger with fmpy's process-wide proxy,
    as ``fmpy.simulate_fmu(logger=...)`` does, neither steals nor breaks twin's messages."""
    out = _ok(
        _run(
            """
            import ctypes
            from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
            from fmpy.logging import addLoggerProxy

            a = FMUPlant(sys.argv[1])
            a.reset()
            stolen = []
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda *args: stolen.append(args))
            addLoggerProxy(ctypes.byref(cb))
            del cb; gc.collect()
            print(fail(a))
            print(len(stolen))
            """,
            c_fmu,
        )
    )
    assert REASON in out[0] and out[1] == "0"


def test_fallback_to_fmpys_shared_proxy(c_fmu):
    """Where the private copy of the proxy cannot be loaded, fmpy's own proxy is used; messages
    still reach their own instance after the newest one is freed."""
    out = _ok(
        _run(
            """
            import twin.fmu_log as fl
            def refuse(*args, **kw):
                raise OSError("noexec")
            fl.shutil.copyfile = refuse
            plants = [FMUPlant(sys.argv[1]) for _ in range(3)]
            for p in plants:
                p.reset()
            import fmpy.logging
            assert fl._PROXY is fmpy.logging.addLoggerProxy
            plants[2].close(); del plants[2]; gc.collect()
            print(fail(plants[0]))
            """,
            c_fmu,
        )
    )
    assert REASON in out[-1]


def test_instantiation_failure_carries_the_fmus_message(c_fmu, edit_fmu):
    """A GUID mismatch: the C FMU explains it through the logger during fmi2Instantiate."""
    from twin.errors import FMUCallError
    from twin.fmu import FMU

    bad = edit_fmu(c_fmu, xml=lambda x: x.replace('guid="{', 'guid="{0', 1))
    with pytest.raises(FMUCallError) as err:
        FMU(bad)
    assert err.value.call == "instantiate"
    assert "does not match this binary's" in str(err.value)


def test_unattributed_message_is_logged_not_lost(caplog):
    """A message whose environment key belongs to no live instance goes to logging."""
    import logging

    from twin import fmu_log

    with caplog.at_level(logging.DEBUG, logger="twin.fmu"):
        fmu_log._dispatch(10**9, b"ghost", 3, b"logStatusError", b"lost in space")
    assert "lost in space" in caplog.text and "ghost" in caplog.text
