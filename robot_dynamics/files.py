"""Output files of the tools: refused before any work starts when they could not be written."""

from __future__ import annotations

from pathlib import Path

from robot_dynamics.errors import ModelError


def writable_path(path: str | Path, what: str) -> Path:
    """`path` as a Path, or ModelError when its folder does not exist or it names a folder (checked up front, so a
    long run does not end in a traceback; missing folders are never created)."""
    p = Path(path)
    folder = p.parent
    if not folder.is_dir():
        raise ModelError(f"cannot write the {what} {p}: the folder {folder} does not exist")
    if p.is_dir():
        raise ModelError(f"cannot write the {what} {p}: it is a folder")
    return p
