"""baselines: the fronts every policy front is scored against (classical and limit fronts)."""

__all__: list[str] = []
