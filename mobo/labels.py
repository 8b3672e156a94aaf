"""How mobo names things in text at the bottom of its layers: NaN-safe numbers and the
strategies' display names. Imports nothing of mobo, so records, costs and reports can all use it."""

from __future__ import annotations

import math

__all__ = ["number", "strategy_label"]


def number(x: float | None, nd: int = 2) -> str:
    """``x`` with ``nd`` decimals; ``"n/a"`` for ``None`` or NaN (a metric with no value)."""
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def strategy_label(strategy: str) -> str:
    """``Grid``, ``MOBO``, or the registry name."""
    return {"grid": "Grid", "mobo": "MOBO"}.get(strategy, strategy)
