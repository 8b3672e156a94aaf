"""Where BoTorch's qLogNEHVI C++ extension is compiled, and saying so the first time.

BoTorch compiles a fused C++ kernel for qLogNEHVI the first time the
acquisition function is built (``torch.utils.cpp_extension.load``; timing in
``docs/mobo.md``), into ``$TORCH_EXTENSIONS_DIR/logei_fused_ext``, and loads
it from there afterwards. Without this module that would be silent, so
a first sweep looks hung at its first BO suggestion.

* :func:`extensions_dir`: ``$TORCH_EXTENSIONS_DIR`` if set, else
  ``<user cache>/aero2-mobo-rl/torch_extensions/py<major><minor>-torch<version>``
  (``platformdirs.user_cache_dir``; one folder per Python and torch version, as
  the compiled kernel is bound to both). Never inside the installed package,
  which may be read-only.
* :func:`use_extensions_dir`: set ``TORCH_EXTENSIONS_DIR`` to it for this
  process (and its children) if it is unset.
* :func:`prepare_kernel`: before the first qLogNEHVI call, print one line to
  stderr when the kernel is not built yet, then build (or load) it.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from importlib import metadata
from pathlib import Path
from typing import TextIO

__all__ = ["APP_NAME", "KERNEL", "extensions_dir", "prepare_kernel", "use_extensions_dir"]

#: The user-cache folder name of the project (as ``twin.build`` uses for FMUs).
APP_NAME = "aero2-mobo-rl"
#: The extension BoTorch compiles (``botorch.acquisition.multi_objective.logei``).
KERNEL = "logei_fused_ext"

_announced = False


def extensions_dir() -> Path:
    """Where torch compiles and finds its C++ extensions for this process."""
    given = os.environ.get("TORCH_EXTENSIONS_DIR")
    if given:
        return Path(given)
    import platformdirs

    tag = f"py{sys.version_info.major}{sys.version_info.minor}-torch{metadata.version('torch')}"
    return Path(platformdirs.user_cache_dir(APP_NAME)) / "torch_extensions" / tag


def use_extensions_dir() -> Path:
    """Set ``TORCH_EXTENSIONS_DIR`` to :func:`extensions_dir` unless it is set; returns it."""
    d = extensions_dir()
    os.environ["TORCH_EXTENSIONS_DIR"] = str(d)
    return d


def _built(d: Path) -> bool:
    return (d / KERNEL / f"{KERNEL}.so").is_file()


def prepare_kernel(out: TextIO | None = None) -> None:
    """Build or load the qLogNEHVI kernel now, saying so first when it is not built yet.

    Sets ``TORCH_EXTENSIONS_DIR`` (:func:`use_extensions_dir`). The line (to
    ``out``, default stderr) is printed once per process, only when BoTorch will
    compile: it has the kernel loader, has not run it yet, no precompiled kernel
    is installed, and the kernel is not in :func:`extensions_dir`. A failed
    compile is BoTorch's business (it warns and uses its pure-Python path).
    """
    global _announced
    try:
        from botorch.acquisition.multi_objective import logei
    except ImportError:
        return
    d = use_extensions_dir()
    load = getattr(logei, "_try_load_fused_kernel", None)
    if load is None or getattr(logei, "_load_attempted", True):
        return  # a BoTorch without the kernel, or already loaded (or failed) in this process
    if not (_announced or _built(d) or importlib.util.find_spec(KERNEL) is not None):
        _announced = True
        print(
            f"compiling a one-time C++ extension for qLogNEHVI into {d} (a minute or two) ...",
            file=out if out is not None else sys.stderr,
            flush=True,
        )
    load()
