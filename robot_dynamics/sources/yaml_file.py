"""YAML files (DH models, node parameter files) read into plain data, or refused with one line naming the file.

Everything a file can do wrong is a ModelError here: unreadable, not UTF-8 (ROS 2 files are UTF-8; the line of the
first bad byte is named), not YAML (the line and PyYAML's problem), nested deeper than the parser's recursion can
go, or an integer too long for Python to convert. PyYAML's safe loader builds aliases as shared objects, so a
billion-laughs file is small in memory; whoever walks the data must still not expand it (see checks.shown).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from robot_dynamics.errors import ModelError
from robot_dynamics.text import one_line

MAX_PROBLEM = 160  # characters of PyYAML's own wording quoted in an error


def load_yaml(path: str | Path, what: str = "file") -> Any:
    """The data of the YAML file at `path` (safe_load); ModelError(source=path) for any problem, `what` naming the
    kind of file where it cannot be read."""
    import yaml

    source = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read the {what}: {exc.strerror or exc}", source=source) from None
    try:
        text = data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ModelError(
            f"not UTF-8 text: byte 0x{data[exc.start]:02x} on line {line} is not valid UTF-8", source=source
        ) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = ""
        if mark is not None:
            at = f" at line {mark.line + 1}"
            if not text[mark.index :].strip():  # PyYAML counts the line after the last one
                at += ", the end of the file"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ModelError(f"not valid YAML{at}: {one_line(problem, limit=MAX_PROBLEM)}", source=source) from None
    except RecursionError:
        raise ModelError("not usable YAML: it is nested too deeply for the parser", source=source) from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ModelError(f"not usable YAML: {one_line(exc, limit=MAX_PROBLEM)}", source=source) from None


__all__ = ["load_yaml"]
