"""Shared fixtures: a built twin FMU (once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def twin_fmu(tmp_path_factory) -> Path:
    """The built-in twin FMU as a user gets it (the C exporter where a compiler is found, else
    pythonfmu), built into a temp folder. Tests of one exporter build it explicitly."""
    from twin.build import build_fmu

    return build_fmu(tmp_path_factory.mktemp("fmu"), exporter="auto").path


# -- process exit ------------------------------------------------------------------------------
# The test process loads many pythonfmu FMUs in-process, and some tests drive
# them into fatal FMI states on purpose; such instances are never freed (see
# twin/fmu.py). pythonfmu's C++ library then occasionally corrupts the heap
# while the interpreter finalizes ("corrupted double-linked list", SIGABRT),
# after every test has passed and the summary is printed. To keep the exit
# status that of the tests, the process ends without interpreter finalization
# once pytest is done.
_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


def pytest_unconfigure(config):
    import os
    import sys

    if _EXIT_STATUS and not hasattr(config, "workerinput"):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS[-1])
