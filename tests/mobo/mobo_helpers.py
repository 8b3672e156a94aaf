"""Helpers of the mobo tests (imported as ``mobo_helpers``: the tests folder is on sys.path)."""

from __future__ import annotations

from pathlib import Path

FAKE_TRIAL = Path(__file__).with_name("fake_trial.py")


def fake_objectives(alpha: float) -> tuple[float, float]:
    """The fake trial's objectives, restated (fake_trial.py is the command under test's stand-in)."""
    return 2.0 + 16.0 * alpha**2, 3.0 + 60.0 * (1.0 - alpha) ** 2


def calls(tmp_path: Path) -> list[tuple[str, str]]:
    """``(event, trial_id)`` lines of the fake trial's calls log."""
    p = tmp_path / "calls.log"
    if not p.exists():
        return []
    return [tuple(line.split()[:2]) for line in p.read_text().splitlines() if line.strip()]
