"""Process exit after pythonfmu FMUs: no write into freed memory (twin.fmu._release_pythonfmu_state).

The binary of pythonfmu (FMI 2.0) and pythonfmu3 (FMI 3.0) releases its
process-wide state twice at exit, the second time in freed heap memory, unless
the adapter resets it while the process runs. valgrind (an independent tool)
sees the bad access in ``finalizePythonInterpreter``; the scenario runs in a
subprocess under it, once through the adapter and once through fmpy alone (the
control: there the access must be seen).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import pytest

from twin.fmu import _release_pythonfmu_state

ROOT = Path(__file__).resolve().parents[2]


def test_the_reset_is_called_for_pythonfmu_binaries_only(tmp_path):
    calls = []
    slave = SimpleNamespace(dll=SimpleNamespace(finalizePythonInterpreter=lambda: calls.append(1)))
    _release_pythonfmu_state(slave, str(tmp_path))  # no resources/slavemodule.txt: not pythonfmu
    assert calls == []
    (tmp_path / "resources").mkdir()
    (tmp_path / "resources" / "slavemodule.txt").write_text("aero2pitch_fmu_slave")
    _release_pythonfmu_state(slave, str(tmp_path))
    assert calls == [1]
    _release_pythonfmu_state(SimpleNamespace(dll=object()), str(tmp_path))  # no such export
    _release_pythonfmu_state(None, str(tmp_path))


_THROUGH_THE_ADAPTER = """
import sys
from twin.errors import FMUCallError
from twin.fmu import FMU

for path in sys.argv[1:]:
    with FMU(path) as f:
        f.initialize()
    with FMU(path) as f:  # a fatal instance, which the adapter keeps
        try:
            f.initialize({"K_sp": -1.0} if "Aero2Pitch" in path else {})
            f.binding(["drive"], ["pitch_deg"]).step([2000.0], 0.1)
        except FMUCallError:
            pass
"""

_THROUGH_FMPY = """
import sys
import fmpy

for path in sys.argv[1:]:
    md = fmpy.read_model_description(path)
    f = fmpy.instantiate_fmu(fmpy.extract(path), md, fmi_type="CoSimulation")
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.terminate()
    f.freeInstance()
"""


def _bad_exit_accesses(script: str, fmus: list[str], log: Path) -> int:
    proc = subprocess.run(
        [
            "valgrind",
            "--tool=memcheck",
            f"--log-file={log}",
            sys.executable,
            "-c",
            textwrap.dedent(script),
            *fmus,
        ],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=ROOT,
        env={**os.environ, "PYTHONMALLOC": "malloc"},  # every allocation visible to valgrind
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = log.read_text()
    # one valgrind error record per block: the frame that made the bad access comes first
    return len(
        re.findall(
            r"Invalid (?:read|write) of size \d+\n==\d+==    at [^\n]*finalizePythonInterpreter",
            text,
        )
    )


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_no_freed_memory_is_written_at_exit_after_pythonfmu_fmus(python_fmu, fmi3_fmu, tmp_path):
    fmus = [str(python_fmu), str(fmi3_fmu)]
    assert _bad_exit_accesses(_THROUGH_FMPY, fmus, tmp_path / "fmpy.log") > 0  # the control
    assert _bad_exit_accesses(_THROUGH_THE_ADAPTER, fmus, tmp_path / "adapter.log") == 0
