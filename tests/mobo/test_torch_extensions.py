"""qLogNEHVI's C++ kernel: compiled under the user's cache (or ``$TORCH_EXTENSIONS_DIR``), never
into the installed package, and a one-time compile is announced once before it runs."""

from __future__ import annotations

import os
import sys
from importlib import metadata
from pathlib import Path

import pytest
from mobo_helpers import fake_objectives, make_study

import mobo
from mobo.strategies import torch_extensions
from mobo.strategies.torch_extensions import KERNEL, extensions_dir, prepare_kernel

PACKAGE = Path(mobo.__file__).resolve().parent


@pytest.fixture
def user_cache(tmp_path, monkeypatch) -> Path:
    """An empty user cache (XDG_CACHE_HOME) and no TORCH_EXTENSIONS_DIR."""
    monkeypatch.delenv("TORCH_EXTENSIONS_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture
def fake_loader(monkeypatch, capsys):
    """BoTorch's kernel loader replaced by one that records what stderr held when it ran and
    "builds" the kernel (an empty .so) into $TORCH_EXTENSIONS_DIR."""
    from botorch.acquisition.multi_objective import logei

    runs: list[str] = []

    def load() -> None:
        if logei._load_attempted:  # as BoTorch's: once per process
            return
        runs.append(capsys.readouterr().err)
        logei._load_attempted = True
        d = Path(os.environ["TORCH_EXTENSIONS_DIR"]) / KERNEL
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{KERNEL}.so").write_bytes(b"")

    monkeypatch.setattr(logei, "_try_load_fused_kernel", load)
    monkeypatch.setattr(logei, "_load_attempted", False)
    monkeypatch.setattr(torch_extensions, "_announced", False)
    return runs


def test_the_default_folder_is_in_the_user_cache_per_python_and_torch(user_cache):
    """XDG's cache folder (what platformdirs gives on Linux), never the package folder."""
    tag = f"py{sys.version_info.major}{sys.version_info.minor}-torch{metadata.version('torch')}"
    assert extensions_dir() == user_cache / "aero2-mobo-rl" / "torch_extensions" / tag
    assert not extensions_dir().is_relative_to(PACKAGE)


def test_torch_extensions_dir_is_honoured(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCH_EXTENSIONS_DIR", str(tmp_path / "mine"))
    assert extensions_dir() == tmp_path / "mine"


def test_the_strategy_points_torch_at_no_folder_inside_the_package(user_cache, fake_loader):
    """A read-only install: nothing may be compiled into ``mobo/``."""
    from mobo.config import StudyConfig
    from mobo.strategies.ax_mobo import MoboStrategy

    MoboStrategy(StudyConfig(strategy="mobo", reference_point=(22.0, 105.6)), (22.0, 105.6))
    prepare_kernel()
    where = Path(os.environ["TORCH_EXTENSIONS_DIR"])
    assert where.is_relative_to(user_cache) and not where.is_relative_to(PACKAGE)
    assert not (PACKAGE / ".cache").exists()


def test_a_compile_is_announced_once_before_it_runs(user_cache, fake_loader, capsys):
    prepare_kernel()
    (before,) = fake_loader  # what stderr held when the compile started
    line = (
        f"compiling a one-time C++ extension for qLogNEHVI into {extensions_dir()} "
        "(a minute or two) ...\n"
    )
    assert before == line
    prepare_kernel()  # loaded now: nothing more said, nothing run again
    assert fake_loader == [before] and capsys.readouterr().err == ""


def test_nothing_is_said_when_the_kernel_is_built(user_cache, fake_loader, capsys):
    d = extensions_dir() / KERNEL
    d.mkdir(parents=True)
    (d / f"{KERNEL}.so").write_bytes(b"")
    prepare_kernel()
    assert fake_loader == [""]  # loaded (from the cache), silently


def test_the_first_bo_suggestion_builds_the_kernel_first_and_sobol_does_not(
    tmp_path, user_cache, fake_loader, capsys
):
    from mobo.strategies.ax_mobo import MoboStrategy
    from mobo.study import Study

    one = [(0.2, "Sobol", fake_objectives(0.2))]
    make_study(tmp_path / "a", "mobo", one, budget=4)
    config = Study.load(tmp_path / "a").config.replace(n_sobol=2)
    recs = Study.load(tmp_path / "a").records()
    (s,) = MoboStrategy(config, (22.0, 105.6)).suggest(recs, 1)
    assert s.generator == "Sobol" and fake_loader == []  # no qLogNEHVI yet: no compile
    two = [*one, (0.7, "Sobol", fake_objectives(0.7))]
    make_study(tmp_path / "b", "mobo", two, budget=4)
    recs = Study.load(tmp_path / "b").records()
    (s,) = MoboStrategy(config, (22.0, 105.6)).suggest(recs, 1)
    assert s.generator == "BoTorch"
    assert len(fake_loader) == 1 and "compiling a one-time C++ extension" in fake_loader[0]
