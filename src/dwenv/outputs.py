"""Where a command writes its results: made and checked before any work is done.

A command given an output it cannot write (a read-only disk, a folder of someone else's,
a path through a file) should say so at once, naming the path, and not after it has
flown its episodes. :func:`prepare_output` makes the folder and writes a probe file in
it; :func:`remove_created` takes back the folders it made when the command then fails.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def prepare_output(path: str | os.PathLike, *, file: bool = False,
                   name: str = "out") -> list[Path]:
    """Make the output folder ``path`` (``file=True``: the folder of the file ``path``)
    and check that a file can be written in it.

    Returns:
        The folders this call created, the outermost first (empty when all existed).

    Raises:
        ValueError: naming ``name = 'path'``, when the folder cannot be made or written
            (its reason, e.g. "Permission denied"), when a folder output names a file,
            or when a file output names a folder.
    """
    target = Path(path)
    if file and target.is_dir():
        raise ValueError(f"{name} = {str(path)!r}: is a folder; give a file name")
    folder = target.parent if file else target
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{name} = {str(path)!r}: {str(folder)!r} is a file, not a folder")
    missing = []
    probe = folder
    while not probe.exists():
        missing.append(probe)
        if probe.parent == probe:
            break
        probe = probe.parent
    created: list[Path] = []
    try:
        for part in reversed(missing):
            if not part.exists():  # "a/.." appears once "a" is made
                part.mkdir()
                created.append(part)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        remove_created(created)
        reason = exc.strerror or type(exc).__name__
        raise ValueError(f"{name} = {str(path)!r}: cannot write there ({reason}); give a "
                         f"folder you can write to") from None
    return created


def remove_created(created: list[Path]) -> None:
    """Remove the folders :func:`prepare_output` made, innermost first, where they are
    still empty (a command that failed before writing anything leaves no trace)."""
    for part in reversed(created):
        try:
            part.rmdir()
        except OSError:
            return  # not empty (something was written), or gone: keep the rest
