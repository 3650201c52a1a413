"""The files modbot writes, done one way everywhere (run folders, study folders, sweeps, plots,
checkpoints, exports, the build cache):

* `write_atomic` / `atomic_path`: write to a temporary file beside the target, fsync it, rename
  it over the target, fsync the folder. A reader sees the old file or the new one, never half of
  one, also after a crash or a power cut (the rename alone is atomic only for the running system;
  the fsyncs make it durable).
* `append_record` / `read_journal`: journals of finished records (a study's tasks.jsonl, a
  sweep's cells.jsonl), one JSON object per line, each line fsynced as it is written; a reader
  leaves out a torn last line (an interrupted write) and refuses a bad line before it by number.
* `hold_folder`: the one process that writes a folder holds an exclusive lock on its `.lock`.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
from pathlib import Path
from typing import IO, Any, Iterator

from modbot.errors import UserError

LOCK = ".lock"  # held by the one process that writes the folder (a training, a study driver)


def fsync_folder(folder: Path) -> None:
    """Make a rename inside `folder` durable (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _temporary(path: Path) -> Path:
    # Keep the suffix last, so that writers that choose a format by it (matplotlib's savefig,
    # Rerun, ONNX) write the right one.
    return path.with_name(f"{path.stem}.tmp{os.getpid()}{path.suffix}")


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path to write `path` through: on a normal exit of the block it is fsynced
    and renamed over `path`; on an exception it is removed and `path` is left as it was."""
    path = Path(path)
    if path.is_dir():  # else the rename fails naming the temporary file, not the user's path
        raise UserError(f"{path} is a folder: this output is one file (name a file in it, or "
                        f"another path).")
    tmp = _temporary(path)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)


def write_atomic(path: Path, data: str | bytes) -> None:
    """`path` holds `data` (text as UTF-8), all of it or, after a crash, what it held before."""
    with atomic_path(Path(path)) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")


def append_record(journal: IO[str], record: dict[str, Any]) -> None:
    """One finished record as one line of an open journal, on disk before this returns (a
    finished task survives a killed process)."""
    journal.write(json.dumps(record) + "\n")
    journal.flush()
    os.fsync(journal.fileno())


def read_journal(path: Path, repair: bool = True, required: tuple[str, ...] = ("policy", "key"),
                 what: str = "cell", types: dict[str, type] | None = None
                 ) -> list[dict[str, Any]]:
    """The finished records in `path` (a sweep's cells.jsonl, a study's tasks.jsonl), each a
    JSON object with the `required` keys. A torn last line (an interrupted write) is left out
    with a note, and dropped from the file where `repair` (a run about to redo that `what`);
    a bad line before it is an error naming the line."""
    path = Path(path)
    if not path.exists():
        return []
    if not path.is_file():
        raise UserError(f"{path}: not a journal of finished {what}s (it is not a file); remove "
                        f"it to redo those {what}s.")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not a journal of finished {what}s ({exc}).") from None
    rows = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            if not isinstance(row, dict) or any(k not in row for k in required):
                raise ValueError(f"not a {what} record")
            for key, kind in (types or {}).items():  # e.g. an id that is a list
                if not isinstance(row[key], kind):
                    raise ValueError(f"its {key} is {type(row[key]).__name__}, not "
                                     f"{kind.__name__}")
        except ValueError as exc:
            if number == len(lines):  # torn by an interruption
                if not repair:
                    print(f"modbot: {path}: leaving out its unfinished last line ({exc}).",
                          file=sys.stderr)
                    break
                print(f"modbot: {path}: dropping its unfinished last line ({exc}); that {what} "
                      "is run again.", file=sys.stderr)
                write_atomic(path, "".join(l + "\n" for l in lines[:number - 1]))
                break
            raise UserError(f"{path}: line {number} is not a {what} record ({exc}); remove the "
                            f"line or the file to redo those {what}s.") from None
        rows.append(row)
    return rows


def hold_folder(folder: Path, what: str) -> IO[str] | None:
    """Claim `folder` for this process: an exclusive lock on `folder/.lock`, held while the
    returned file stays open (and released by the kernel when the process ends, however it
    ends). A second process that would write the same folder (two studies on one --out, a
    `modbot train --resume` on a run a study is training) gets a UserError instead of
    interleaving its writes with the first one's. `what` names the work in that message.
    Platforms without `fcntl` (Windows) get no lock (None)."""
    try:
        import fcntl
    except ImportError:
        return None
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK
    if lock.exists() and not lock.is_file():
        raise UserError(f"{lock} is not a file (modbot keeps its folder lock there); remove it, "
                        f"then run {what} again.")
    handle = lock.open("a+")
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise UserError(f"{folder} is in use by {holder}; wait for it to end or stop it (kill "
                        f"-TERM <pid> saves and stops), then run {what} again.") from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"pid {os.getpid()} ({' '.join(['modbot', *sys.argv[1:]])[:200]})\n")
    handle.flush()
    return handle


def release_folder(handle: IO[str] | None) -> None:
    if handle is not None and not handle.closed:
        handle.close()
