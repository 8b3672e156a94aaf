"""The console scripts of pyproject.toml's ``[project.scripts]``: each names the function that
the package's ``python -m`` entry point calls, and answers ``--help``."""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPECTED = {"aero2-twin": "twin", "aero2-rl": "rl", "aero2-mobo": "mobo", "aero2-deploy": "deploy"}


def _scripts() -> dict[str, str]:
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["project"]["scripts"]


def _resolve(target: str):
    module, _, attr = target.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _dash_m_target(package: str) -> str:
    """``module:function`` that ``python -m <package>`` calls, read from its ``__main__.py``."""
    tree = ast.parse((ROOT / package / "__main__.py").read_text())
    imported = {
        alias.asname or alias.name: f"{package}{'.' if node.module else ''}{node.module or ''}"
        if node.level
        else node.module
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }
    called = [
        n.func.id
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in imported
    ]
    assert len(called) == 1, f"{package}/__main__.py calls {called}"
    return f"{imported[called[0]]}:{called[0]}"


def test_the_scripts_are_declared():
    assert set(_scripts()) == set(EXPECTED)


@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_a_script_calls_what_python_dash_m_calls(script):
    target = _scripts()[script]
    assert target == _dash_m_target(EXPECTED[script])
    fn = _resolve(target)
    assert callable(fn)
    # a console script calls it without arguments: argv must default to None (sys.argv)
    params = list(inspect.signature(fn).parameters.values())
    assert all(p.default is not inspect.Parameter.empty for p in params), params
    if params:
        assert params[0].default is None


@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_a_script_answers_help(script):
    module, _, attr = _scripts()[script].partition(":")
    code = f"import sys; from {module} import {attr}; sys.exit({attr}(['--help']))"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage:"), done.stdout
    assert f"python -m {EXPECTED[script]}" in done.stdout
