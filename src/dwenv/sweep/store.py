"""What a sweep keeps on disk, so that a killed sweep loses nothing it finished.

Two JSON-lines files in the output folder:

- ``chunks.jsonl``: the journal, one line per finished chunk (a cell's episodes
  ``first .. first + n - 1``), written the moment the chunk comes back;
- ``cells.jsonl``: the results, one record per finished cell, with the whole config, the
  dwenv version, the aggregates and every episode's statistics.

Each line is written whole and flushed to disk (``os.fsync``) before the next; a kill
mid-write leaves at most one partial last line, which reading skips. Running the same
spec into the same folder again reads both files and runs only what is missing.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from dwenv.provenance import dumps


def append_line(path: Path, record: dict) -> None:
    """Append one strict-JSON line and flush it to disk."""
    with path.open("a") as fh:
        fh.write(dumps(record, indent=None) + "\n")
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

    def finished_cells(self) -> dict[str, dict]:
        return {r["cell"]: r for r in read_lines(self.cells_path)}

    def finished_chunks(self) -> dict[tuple[str, int], dict]:
        return {(r["cell"], r["first"]): r for r in read_lines(self.chunks_path)}

    def add_chunk(self, record: dict) -> None:
        append_line(self.chunks_path, record)

    def add_cell(self, record: dict) -> None:
        append_line(self.cells_path, record)
