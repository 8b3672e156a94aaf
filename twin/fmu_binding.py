"""The hot loop of an FMU: :class:`Binding` sets fixed real inputs, steps, reads fixed real outputs.

Part of the adapter (:mod:`twin.fmu`, which creates bindings with
:meth:`twin.fmu.FMU.binding`); it works on the adapter's instance directly.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from typing import Any, Protocol

from .errors import FMUCallError
from .fmu_variable import Variable

__all__ = ["Binding"]


class _Adapter(Protocol):
    """What a binding uses of the :class:`twin.fmu.FMU` that made it: the adapter's own state.

    A protocol rather than the class, so that this module stays below :mod:`twin.fmu`.
    """

    _slave: Any
    _life: Any
    _label: str
    time: float

    @property
    def is_fmi3(self) -> bool: ...

    def _check_alive(self, call: str) -> None: ...

    def _not_initialized(self) -> str: ...

    def _wrap(self, call: str, exc: Exception) -> FMUCallError: ...


class _StatusError(RuntimeError):
    """An FMI call returned discard, error or fatal (what fmpy's FMICallException says)."""

    def __init__(self, function: str, status: int):
        super().__init__(f"{function} failed with status {status}")
        self.function, self.status = function, status


def _raw(slave: Any, name: str):
    """``slave.<name>`` without fmpy's per-call Python layer, with the same status check.

    fmpy's methods go through ``_FMU._call`` (a dict lookup, the optional FMI call logger,
    the status check), a Python layer per call that is a sizeable part of a compiled FMU's
    whole step. The binding calls the same ctypes function (argument types set by fmpy) and raises
    on a status above warning, as fmpy does. Deliberately bypassed: fmpy's call logger,
    which twin never enables. Falls back to the public method if fmpy's internals change
    (no ``_functions`` table of ctypes functions returning the status as an int).
    """
    table = getattr(slave, "_functions", None)
    fn = table.get(name) if isinstance(table, dict) else None
    fast = isinstance(fn, ctypes._CFuncPtr) and getattr(fn, "restype", None) is ctypes.c_int
    if not fast or getattr(slave, "fmiCallLogger", None) is not None:
        return getattr(slave, name)

    def call(*args):
        res = fn(*args)
        if res > 1:  # fmi2Warning / fmi3Warning
            raise _StatusError(name, res)
        return res

    return call


class Binding:
    """Set fixed real inputs, step, read fixed real outputs: the hot loop.

    Calls the FMI functions directly with ctypes arrays allocated once; every
    FMI status is still checked (fmpy raises on error, turned into
    :class:`FMUCallError` with the simulation time).
    """

    def __init__(self, fmu: _Adapter, inputs: Sequence[Variable], outputs: Sequence[Variable]):
        self._fmu = fmu
        self.inputs = [v.name for v in inputs]
        self.outputs = [v.name for v in outputs]
        n_in, n_out = len(inputs), len(outputs)
        self._n_in, self._n_out = n_in, n_out
        self._vr_in = (ctypes.c_uint * n_in)(*[v.value_reference for v in inputs])
        self._vr_out = (ctypes.c_uint * n_out)(*[v.value_reference for v in outputs])
        self._val_in = (ctypes.c_double * n_in)()
        self._val_out = (ctypes.c_double * n_out)()
        s = fmu._slave
        if fmu.is_fmi3:
            self._set = _raw(s, "fmi3SetFloat64")
            self._get = _raw(s, "fmi3GetFloat64")
            self._do = self._do3
        else:
            self._set = _raw(s, "fmi2SetReal")
            self._get = _raw(s, "fmi2GetReal")
            self._do = _raw(s, "fmi2DoStep")

    def _do3(self, c, t, dt, no_set):
        f = self._fmu._slave
        ev, term, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
        f.fmi3DoStep(
            c,
            t,
            dt,
            no_set,
            ctypes.byref(ev),
            ctypes.byref(term),
            ctypes.byref(early),
            ctypes.byref(last),
        )
        if term.value:
            raise RuntimeError("the FMU asked to terminate")

    def read(self) -> tuple[float, ...]:
        """Current values of the bound outputs."""
        fmu = self._fmu
        fmu._check_alive("get")
        try:
            if fmu.is_fmi3:
                self._get(
                    fmu._slave.component, self._vr_out, self._n_out, self._val_out, self._n_out
                )
            else:
                self._get(fmu._slave.component, self._vr_out, self._n_out, self._val_out)
        except Exception as exc:
            raise fmu._wrap("fmi3GetFloat64" if fmu.is_fmi3 else "fmi2GetReal", exc) from exc
        return tuple(self._val_out)

    def step(self, values: Sequence[float], dt: float) -> tuple[float, ...]:
        """Set the inputs to ``values``, advance ``dt`` [s], return the outputs."""
        fmu = self._fmu
        if fmu._life.phase != "initialized":
            fmu._check_alive("fmi3DoStep" if fmu.is_fmi3 else "fmi2DoStep")
            raise FMUCallError(fmu._label, "doStep", fmu.time, detail=fmu._not_initialized())
        c = fmu._slave.component
        val_in = self._val_in
        for i in range(self._n_in):
            val_in[i] = values[i]
        fmi3 = fmu.is_fmi3
        call = "fmi3SetFloat64" if fmi3 else "fmi2SetReal"
        try:
            if fmi3:
                self._set(c, self._vr_in, self._n_in, val_in, self._n_in)
            else:
                self._set(c, self._vr_in, self._n_in, val_in)
            call = "fmi3DoStep" if fmi3 else "fmi2DoStep"
            self._do(c, fmu.time, dt, 1)
            fmu.time += dt
            call = "fmi3GetFloat64" if fmi3 else "fmi2GetReal"
            if fmi3:
                self._get(c, self._vr_out, self._n_out, self._val_out, self._n_out)
            else:
                self._get(c, self._vr_out, self._n_out, self._val_out)
        except Exception as exc:
            raise fmu._wrap(call, exc) from exc
        return tuple(self._val_out[:])  # via a slice: half the cost of tuple() on the ctypes array
