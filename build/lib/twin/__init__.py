"""twin: the Aero 2 pitch digital twin (plant, FMU build, fmpy adapter, gymnasium env).

``import twin`` is light: it does not import fmpy, torch or gymnasium's
heavy parts; those load when used.
"""

from .errors import (
    FMUCallError,
    FMUError,
    ModelDescriptionError,
    NonFiniteSignalError,
    NotAnFMUError,
    PlatformError,
    TwinError,
    UnsupportedFMUError,
    VariableKindError,
    VariableMapError,
    VariableNotFoundError,
)
from .plant import Aero2Params, Aero2Plant
from .simulator import FMUPlant, PythonPlant, Signals
from .varmap import Signal, VariableMap

__all__ = [
    "Aero2Params",
    "Aero2Plant",
    "FMUCallError",
    "FMUError",
    "FMUPlant",
    "ModelDescriptionError",
    "NonFiniteSignalError",
    "NotAnFMUError",
    "PlatformError",
    "PythonPlant",
    "Signal",
    "Signals",
    "TwinError",
    "UnsupportedFMUError",
    "VariableKindError",
    "VariableMap",
    "VariableMapError",
    "VariableNotFoundError",
]
