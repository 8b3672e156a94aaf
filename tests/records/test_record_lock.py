"""Read-modify-writes of a record under its lock: two processes updating one ``result.json``
lose nothing; the lock file is never followed through a link; records kept aside."""

from __future__ import annotations

import multiprocessing as mp
import os

import pytest

from records import (
    RecordError,
    TrialResult,
    keep_aside,
    read_result,
    record_lock,
    update_result,
    write_result,
)

#: Updates per process: enough that unserialized read-modify-writes of two processes
#: started together overlap (each one reads, validates and rewrites the whole record).
N_UPDATES = 40


def _completed(trial_id: str = "0001") -> TrialResult:
    return TrialResult(
        trial_id=trial_id,
        status="completed",
        alpha=0.5,
        seed=0,
        objectives={"tracking_error_deg": 1.0, "power_w": 2.0},
    )


def _add_labels(trial_dir: str, prefix: str, start: mp.synchronize.Event) -> None:
    start.wait()
    for i in range(N_UPDATES):
        label = f"{prefix}{i}"

        def add(r: TrialResult, label: str = label) -> TrialResult:
            evals = [*r.extra.get("evaluations", []), {"label": label}]
            return r.model_copy(update={"extra": {**r.extra, "evaluations": evals}})

        update_result(trial_dir, add)


def test_two_processes_updating_one_result_lose_no_update(tmp_path):
    """Each process appends its own labels; every label of both must be in the record."""
    write_result(tmp_path, _completed())
    ctx = mp.get_context("fork")
    start = ctx.Event()
    procs = [ctx.Process(target=_add_labels, args=(str(tmp_path), p, start)) for p in "ab"]
    for p in procs:
        p.start()
    start.set()  # both begin together
    for p in procs:
        p.join(timeout=120)
        assert p.exitcode == 0
    labels = [e["label"] for e in read_result(tmp_path).extra["evaluations"]]
    expected = {f"{p}{i}" for p in "ab" for i in range(N_UPDATES)}
    assert len(labels) == 2 * N_UPDATES and set(labels) == expected
    assert (tmp_path / ".result.json.lock").is_file()  # beside the record


def _hold(path: str, held: mp.synchronize.Event, release: mp.synchronize.Event) -> None:
    with record_lock(path):
        held.set()
        release.wait(30)


def test_the_lock_excludes_another_process_until_released(tmp_path):
    import fcntl

    record = tmp_path / "result.json"
    ctx = mp.get_context("fork")
    held, release = ctx.Event(), ctx.Event()
    p = ctx.Process(target=_hold, args=(str(record), held, release))
    p.start()
    try:
        assert held.wait(30)
        fd = os.open(tmp_path / ".result.json.lock", os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):  # the other process holds it
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
    finally:
        release.set()
        p.join(30)
    with record_lock(record):  # released when the holder leaves its block
        pass


def test_a_link_in_place_of_the_lock_file_is_refused_not_followed(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    target = outside / "victim"
    trial = tmp_path / "trial"
    trial.mkdir()
    os.symlink(target, trial / ".result.json.lock")
    with pytest.raises(RecordError, match=r"\.result\.json\.lock: is a symbolic link"):
        with record_lock(trial / "result.json"):
            pass
    assert not target.exists()  # not created through the link


def test_update_result_names_a_missing_record(tmp_path):
    with pytest.raises(RecordError, match="result.json: file not found"):
        update_result(tmp_path, lambda r: r)


def test_keep_aside_moves_the_file_under_a_time_stamped_name_never_over_another(tmp_path):
    kept = []
    for text in ("first", "second"):
        p = tmp_path / "result.json"
        p.write_text(text)
        kept.append(keep_aside(p, "corrupt"))
        assert not p.exists()
    assert kept[0] != kept[1]  # same second: the second gets its own name
    assert [k.read_text() for k in kept] == ["first", "second"]
    for k in kept:
        assert k.parent == tmp_path and k.name.startswith("result.json.corrupt-")
        stamp = k.name.removeprefix("result.json.corrupt-")[:16]
        assert len(stamp) == 16 and stamp[8] == "T" and stamp.endswith("Z"), stamp


def test_a_truncated_gzip_record_is_named_truncated(tmp_path):
    import gzip
    import json

    from records import read_json

    p = tmp_path / "table.json.gz"
    whole = gzip.compress(json.dumps({"rows": list(range(5000))}).encode())
    p.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(RecordError, match=r"table\.json\.gz: truncated gzip file") as err:
        read_json(p)
    assert "\n" not in str(err.value)
