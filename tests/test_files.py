"""modbot/files.py: the one way modbot writes files (atomic writes, journals, the folder lock)."""

from __future__ import annotations

import json

import pytest

from modbot.errors import UserError
from modbot.files import (append_record, atomic_path, hold_folder, read_journal, release_folder,
                          write_atomic)


def test_an_atomic_write_replaces_whole_or_not_at_all(tmp_path):
    target = tmp_path / "table.csv"
    write_atomic(target, "a,b\n1,2\n")
    assert target.read_text() == "a,b\n1,2\n"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half a tab")
        raise RuntimeError("interrupted")  # e.g. a plot that fails half-way
    assert target.read_text() == "a,b\n1,2\n"  # the old file, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]  # no temporary left
    write_atomic(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"


def test_an_atomic_write_over_a_folder_names_the_folder_not_a_temporary(tmp_path):
    folder = tmp_path / "calibration.json"
    folder.mkdir()
    with pytest.raises(UserError, match=rf"{folder} is a folder") as err:
        write_atomic(folder, "{}")
    assert ".tmp" not in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibration.json"]


def test_a_temporary_keeps_the_suffix_writers_choose_a_format_by(tmp_path):
    with atomic_path(tmp_path / "curves.png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_bytes(b"png")


def test_a_journal_survives_a_torn_last_line_and_refuses_a_bad_one_before_it(tmp_path, capsys):
    path = tmp_path / "tasks.jsonl"
    with path.open("a") as f:
        for i in range(3):
            append_record(f, {"id": f"t{i}", "result": i})
    path.write_text(path.read_text() + '{"id": "t3", "res')  # a write cut by a kill
    assert [r["id"] for r in read_journal(path, repair=False, required=("id",))] == ["t0", "t1",
                                                                                       "t2"]
    assert "leaving out its unfinished last line" in capsys.readouterr().err
    assert path.read_text().endswith('"res')  # a reader changes nothing
    read_journal(path, repair=True, required=("id",))
    assert path.read_text().splitlines()[-1] == json.dumps({"id": "t2", "result": 2})
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "[1, 2]", lines[1]]) + "\n")
    with pytest.raises(UserError, match="line 2 is not a task record"):
        read_journal(path, required=("id",), what="task")
    path.unlink()
    path.mkdir()
    with pytest.raises(UserError, match="it is not a file"):
        read_journal(path, required=("id",), what="task")


def test_a_folder_lock_is_exclusive_and_a_lock_that_is_a_folder_is_a_user_error(tmp_path):
    held = hold_folder(tmp_path / "run", "modbot train")
    try:
        with pytest.raises(UserError, match="is in use by pid"):
            hold_folder(tmp_path / "run", "modbot train")
    finally:
        release_folder(held)
    release_folder(hold_folder(tmp_path / "run", "modbot train"))  # free again
    (tmp_path / "other" / ".lock").mkdir(parents=True)
    with pytest.raises(UserError, match=r"\.lock is not a file"):
        hold_folder(tmp_path / "other", "modbot study run")


def test_a_study_table_written_before_later_columns_existed_still_reads(tmp_path):
    # Study folders written before the diagnosis columns (docs/results/studies/fast-sac, say)
    # must still report: the later columns read as empty, a missing older one is refused.
    from modbot.study.tables import LATER_RESULT_COLUMNS, RESULT_COLUMNS, read_csv

    old = [c for c in RESULT_COLUMNS if c not in LATER_RESULT_COLUMNS]
    path = tmp_path / "results.csv"
    path.write_text(",".join(old) + "\n" + ",".join("1" for _ in old) + "\n")
    rows = read_csv(path, RESULT_COLUMNS, later=LATER_RESULT_COLUMNS)
    assert rows[0]["detection_rate"] == "" and rows[0]["success_rate"] == "1"
    path.write_text(",".join(old[1:]) + "\n")
    with pytest.raises(UserError, match="no column study"):
        read_csv(path, RESULT_COLUMNS, later=LATER_RESULT_COLUMNS)
