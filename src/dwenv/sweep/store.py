"""What a sweep keeps on disk, so that a killed sweep loses nothing it finished.

Two JSON-lines files in the output folder:

- ``chunks.jsonl``: the journal, one line per finished chunk (a cell's episodes
  ``first .. first + n - 1``), written the moment the chunk comes back;
- ``cells.jsonl``: the results, one record per finished cell, with the whole config, the
  dwenv version, the aggregates and every episode's statistics.

Each line is written whole and flushed to disk (``os.fsync``) before the next; a kill
mid-write leaves at most one partial last line, which reading skips (and the next line
written starts on a line of its own). Running the same spec into the same folder again
reads both files and runs only what is missing. One run at a time writes a folder
(:meth:`SweepStore.writing`, a lock the system drops when its process ends, killed or
not).
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

from dwenv.provenance import dumps

try:
    import fcntl
except ImportError:  # not POSIX: no lock, one run a folder is then the user's care
    fcntl = None


def append_line(path: Path, record: dict) -> None:
    """Append one strict-JSON line and flush it to disk. Where a killed write left the
    file without its last newline, the torn line is ended first, so that it stays one
    unreadable line apart and does not swallow this one."""
    line = (dumps(record, indent=None) + "\n").encode()
    with path.open("ab+") as fh:
        end = fh.seek(0, os.SEEK_END)
        if end:
            fh.seek(end - 1)
            if fh.read(1) != b"\n":
                line = b"\n" + line
        fh.write(line)  # append mode: at the end, wherever the reads left the position
        fh.flush()
        os.fsync(fh.fileno())


def read_lines(path: Path) -> list[dict]:
    """Every complete line of a JSON-lines file (a torn last line is skipped)."""
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # the last line of a killed write
    return out


class SweepStore:
    """The output folder of one sweep."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.cells_path = self.out / "cells.jsonl"
        self.chunks_path = self.out / "chunks.jsonl"

    @contextlib.contextmanager
    def writing(self):
        """Hold the folder for one run: a second run into it at the same time would fly
        the same cells again and interleave its lines with this one's.

        Raises:
            ValueError: another process holds it (its pid named).
        """
        if fcntl is None:
            yield
            return
        fh = (self.out / ".lock").open("a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            fh.close()
            raise ValueError(f"out = {str(self.out)!r}: another run (pid {holder}) is writing "
                             "there; wait for it to end, or give another output folder"
                             ) from None
        try:
            fh.truncate(0)
            fh.write(str(os.getpid()))
            fh.flush()
            yield
        finally:
            fh.close()  # and with it the lock

    def finished_cells(self) -> dict[str, dict]:
        return {r["cell"]: r for r in read_lines(self.cells_path)}

    def finished_chunks(self) -> dict[tuple[str, int], dict]:
        return {(r["cell"], r["first"]): r for r in read_lines(self.chunks_path)}

    def add_chunk(self, record: dict) -> None:
        append_line(self.chunks_path, record)

    def add_cell(self, record: dict) -> None:
        append_line(self.cells_path, record)
