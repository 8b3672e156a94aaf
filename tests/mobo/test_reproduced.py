"""studies/reproduced.py: trials paired by weights and seed, against a study or a table."""

from __future__ import annotations

import json
import shutil

from mobo_helpers import load_benchmark

from mobo.replay import ReplayTable
from mobo.sweep import run_sweep


def test_a_study_against_its_own_replay_table_and_against_a_changed_copy(
    fake_config, tmp_path, monkeypatch, capsys
):
    reproduced = load_benchmark("reproduced")
    study = tmp_path / "grid"
    run_sweep(study, fake_config("grid", budget=3), out=None)
    table = ReplayTable.from_studies([study]).save(tmp_path / "table.json")
    copy = tmp_path / "copy"
    shutil.copytree(study, copy)
    res = copy / "trials" / "0001" / "result.json"
    data = json.loads(res.read_text())
    data["objectives"]["tracking_error_deg"] += 1e-12  # one bit of difference is a difference
    res.write_text(json.dumps(data))

    def run(*argv):
        monkeypatch.setattr("sys.argv", ["reproduced.py", *map(str, argv)])
        code = reproduced.main()
        return code, capsys.readouterr().out

    code, out = run("trials", study, table)
    assert code == 0 and out.startswith("3 of 3 completed trials") and out.endswith(": 3\n")
    code, out = run("trials", copy, table)
    assert code == 1 and out.startswith("3 of 3 completed trials") and out.endswith(": 2\n")
