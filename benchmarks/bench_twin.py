"""Twin benchmark: cost per step of the twin FMUs (C and pythonfmu) through the adapter vs the pure-Python plant.

Same process, same input sequence, interleaved passes (the best pass of each
counts; the machine is shared, so CPU time of the process is the figure and
wall time is recorded beside it). Both FMUs are built fresh into a temporary
folder by :func:`twin.build.build_fmu` (``exporter="c"`` and
``exporter="pythonfmu"``; the C rows are left out where no C compiler is
found). Measured paths, each for ``--steps`` steps of 0.1 s (10 RK4 substeps
each), ``<x>`` = ``c`` or ``pythonfmu``:

* ``python_plant``: :class:`twin.simulator.PythonPlant` (:mod:`twin.plant` directly),
* ``<x>_fmu_plant``: :class:`twin.simulator.FMUPlant` (variable map + ``Binding``),
  the path the environment uses,
* ``<x>_binding``: :meth:`twin.fmu.FMU.binding` alone (set, doStep, get),
* ``<x>_by_name``: ``FMU.set`` + ``FMU.step`` + ``FMU.get_many`` (the generic path),

plus the cost of one ``reset`` (re-initialization with 16 start values) for
each plant, and ``c_model_only``: the C FMU's own cost, a C driver compiled
with the FMU's sources and flags calling set, doStep, get ``--steps`` x 50
times without Python (what is left of ``c_binding`` is fmpy/ctypes).

Usage::

    nice .venv/bin/python benchmarks/bench_twin.py [--steps 20000] [--repeats 5]

Prints the ratios and writes ``benchmarks/results/twin.json`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from records import write_json_atomic  # noqa: E402
from twin.build import build_fmu, find_c_compiler  # noqa: E402
from twin.fmu import FMU, fmpy_version  # noqa: E402
from twin.simulator import FMUPlant, PythonPlant  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "twin.json"
DT = 0.1


def _inputs(n: int) -> list[float]:
    """A deterministic, varied voltage sequence [V] (keeps the beam within +-60 deg)."""
    return [6.0 + 4.0 * math.sin(0.05 * k) + 2.0 * math.sin(0.31 * k) for k in range(n)]


def _timed(fn, *args) -> tuple[float, float]:
    c0, w0 = time.process_time(), time.perf_counter()
    fn(*args)
    return time.process_time() - c0, time.perf_counter() - w0


def _plant_loop(plant, us):
    plant.reset()
    step = plant.step
    for u in us:
        step(u)


def _binding_loop(fmu, io, us):
    fmu.initialize()
    step = io.step
    for u in us:
        step((u,), DT)


def _by_name_loop(fmu, us):
    fmu.initialize()
    for u in us:
        fmu.set("u", u)
        fmu.step(DT)
        fmu.get_many(["theta", "omega", "power"])


def _reset_loop(plant, n):
    for k in range(n):
        plant.reset(theta0=0.01 * (k % 5))


_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"
#include "aero2pitch_model.h"
int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 1000000, k;
    fmi2CallbackFunctions cb = {0};
    fmi2ValueReference vu = A2_VR_u, vo[3] = {A2_VR_theta, A2_VR_omega, A2_VR_power};
    double out[3], t = 0.0, acc = 0.0, u;
    struct timespec a, b;
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, A2_GUID, "", &cb, 0, 0);
    if (!c || fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) || fmi2EnterInitializationMode(c)
        || fmi2ExitInitializationMode(c)) return 2;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &a);
    for (k = 0; k < n; k++) {
        u = 6.0 + 4.0 * (double)(k % 13) / 13.0;
        if (fmi2SetReal(c, &vu, 1, &u) || fmi2DoStep(c, t, 0.1, 1) || fmi2GetReal(c, vo, 3, out)) return 3;
        t += 0.1;
        acc += out[0];
    }
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &b);
    printf("%.17g %g\n", ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / (double)n / 1e3, acc);
    fmi2FreeInstance(c);
    return 0;
}
"""


def _c_model_only(fmu: Path, steps: int, repeats: int) -> float:
    """CPU us per set + doStep + get of the C FMU's own code (best of ``repeats``), no Python involved."""
    from twin.exporters.c import C_FLAGS, toolchain

    tc = toolchain()
    with tempfile.TemporaryDirectory(prefix="bench_cmodel_") as tmp:
        tmp = Path(tmp)
        with zipfile.ZipFile(fmu) as z:
            for name in z.namelist():
                if name.startswith("sources/"):
                    (tmp / Path(name).name).write_bytes(z.read(name))
        (tmp / "driver.c").write_text(_DRIVER)
        flags = [f for f in C_FLAGS if f not in ("-shared", "-fPIC", "-fvisibility=hidden")]
        exe = tmp / "driver"
        subprocess.run(
            [
                *tc.compiler,
                *flags,
                "-I",
                str(tc.include_dir),
                "-I",
                str(tmp),
                "-o",
                str(exe),
                str(tmp / "driver.c"),
                str(tmp / "aero2pitch.c"),
                "-lm",
            ],
            check=True,
        )
        return min(
            float(
                subprocess.run(
                    [str(exe), str(steps)], check=True, capture_output=True, text=True
                ).stdout.split()[0]
            )
            for _ in range(repeats)
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per pass (default 20000)")
    ap.add_argument("--resets", type=int, default=500, help="resets per pass (default 500)")
    ap.add_argument(
        "--repeats", type=int, default=5, help="interleaved passes; the best counts (default 5)"
    )
    ap.add_argument("--out", type=Path, default=RESULTS, help="result file (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeats < 1 or args.resets < 1:
        ap.error("--steps, --resets and --repeats must be positive")

    exporters = ["c", "pythonfmu"] if find_c_compiler() is not None else ["pythonfmu"]
    if "c" not in exporters:
        print("no C compiler found ($CC, cc or gcc): measuring the pythonfmu FMU only")
    us = _inputs(args.steps)
    py = PythonPlant(dt=DT)
    cases: dict[str, tuple] = {"python_plant": (_plant_loop, py, us)}
    resets: dict[str, object] = {"python_plant": py}
    opened: list = []
    built = {}
    with tempfile.TemporaryDirectory(prefix="bench_twin_") as tmp:
        try:
            for ex in exporters:
                built[ex] = build_fmu(Path(tmp) / ex, exporter=ex)
                fp = FMUPlant(built[ex].path, dt=DT)
                raw = FMU(built[ex].path)
                opened += [fp, raw]
                io = raw.binding(["u"], ["theta", "omega", "power"])
                cases[f"{ex}_fmu_plant"] = (_plant_loop, fp, us)
                cases[f"{ex}_binding"] = (_binding_loop, raw, io, us)
                cases[f"{ex}_by_name"] = (_by_name_loop, raw, us)
                resets[f"{ex}_fmu_plant"] = fp
            best: dict[str, tuple[float, float]] = {}
            best_reset: dict[str, tuple[float, float]] = {}
            for _ in range(args.repeats):
                for name, (fn, *rest) in cases.items():
                    cpu, wall = _timed(fn, *rest)
                    if name not in best or cpu < best[name][0]:
                        best[name] = (cpu, wall)
                for name, plant in resets.items():
                    cpu, wall = _timed(_reset_loop, plant, args.resets)
                    if name not in best_reset or cpu < best_reset[name][0]:
                        best_reset[name] = (cpu, wall)
            c_model = (
                _c_model_only(built["c"].path, 50 * args.steps, args.repeats)
                if "c" in built
                else None
            )
        finally:
            for obj in opened:
                obj.close()

    per_step = {
        k: {"cpu_us": 1e6 * c / args.steps, "wall_us": 1e6 * w / args.steps}
        for k, (c, w) in best.items()
    }
    per_reset = {
        k: {"cpu_us": 1e6 * c / args.resets, "wall_us": 1e6 * w / args.resets}
        for k, (c, w) in best_reset.items()
    }
    if c_model is not None:
        per_step["c_model_only"] = {"cpu_us": c_model, "wall_us": None}
    python_us = per_step["python_plant"]["cpu_us"]
    ratios = {
        f"{ex}_fmu_plant_over_python_plant": per_step[f"{ex}_fmu_plant"]["cpu_us"] / python_us
        for ex in exporters
    }
    if "c" in exporters:
        ratios["pythonfmu_fmu_plant_over_c_fmu_plant"] = (
            per_step["pythonfmu_fmu_plant"]["cpu_us"] / per_step["c_fmu_plant"]["cpu_us"]
        )
    import pythonfmu

    from twin.exporters.c import toolchain

    result = {
        "command": " ".join(
            ["nice .venv/bin/python benchmarks/bench_twin.py", *(argv or sys.argv[1:])]
        ).strip(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average_1_5_15": list(os.getloadavg()),
        },
        "versions": {
            "fmpy": fmpy_version(),
            "pythonfmu": pythonfmu.__version__,
            "c_compiler": toolchain().version if "c" in exporters else None,
        },
        "fmus": {
            ex: {"exporter": b.exporter, "built_in": "a temporary folder"}
            for ex, b in built.items()
        },
        "settings": {
            "dt_s": DT,
            "inner_step_s": 0.01,
            "steps": args.steps,
            "resets": args.resets,
            "repeats": args.repeats,
            "statistic": "best pass, process CPU time",
        },
        "cost_per_step": per_step,
        "cost_per_reset": per_reset,
        "ratios": ratios,
    }
    write_json_atomic(args.out, result)
    print(f"cost per step (best of {args.repeats} x {args.steps} steps, CPU time):")
    for name, v in per_step.items():
        wall = "" if v["wall_us"] is None else f"   (wall {v['wall_us']:.2f} us)"
        print(f"  {name:<22} {v['cpu_us']:8.2f} us{wall}")
    print("cost per reset:")
    for name, v in per_reset.items():
        print(f"  {name:<22} {v['cpu_us']:8.2f} us   (wall {v['wall_us']:.2f} us)")
    for name, r in ratios.items():
        print(f"{name}: {r:.2f}x")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
