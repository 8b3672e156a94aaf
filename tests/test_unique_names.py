"""Test modules have unique basenames: pytest's default import mode (rootdir-relative, no
``__init__.py`` in the test folders) refuses to collect two ``test_x.py`` in two folders."""

from collections import Counter
from pathlib import Path


def test_no_two_test_modules_share_a_name():
    names = Counter(p.name for p in (Path(__file__).parent).rglob("test_*.py"))
    assert not [n for n, c in names.items() if c > 1], names.most_common(3)
