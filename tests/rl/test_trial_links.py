"""A trial folder holding a symbolic link is refused by ``rl train``: nothing is written through it.

SB3's logger writes ``logs/progress.csv``, the learning curve is appended to
``validation_curve.csv``: through a link either would land outside the folder. The
command must stop before training with one line naming the link, write no result, and
leave the link's target as it was.
"""

from __future__ import annotations

import pytest
from rl_helpers import rl_command


@pytest.mark.parametrize("name", ["logs", "validation_curve.csv", "result.json"])
def test_rl_train_refuses_a_link_in_the_trial_folder(make_trial, tmp_path, name):
    outside = tmp_path / "outside"
    outside.mkdir()
    target = outside if name == "logs" else outside / "precious.txt"
    if name != "logs":
        target.write_text("keep me\n")
    d = make_trial()
    link = d / name
    link.symlink_to(target)
    p = rl_command("train", str(d))
    out, _ = p.communicate(timeout=120)
    lines = out.strip().splitlines()
    assert p.returncode == 2, out
    assert len(lines) == 1 and str(link) in lines[0] and "symbolic link" in lines[0]
    assert sorted(x.name for x in outside.iterdir()) == ([] if name == "logs" else ["precious.txt"])
    if name != "logs":
        assert target.read_text() == "keep me\n"
    assert link.is_symlink()  # left as it was
