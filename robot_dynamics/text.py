"""Text for messages: a problem quoted in one line.

Not in errors.py, whose contents the compiled kernels depend on (StateError): an edit there invalidates them.
"""

from __future__ import annotations


def one_line(problem: BaseException | str, *, limit: int | None = None, last: bool = False) -> str:
    """A problem's text as one line of an error message: its whitespace collapsed, an exception without text named
    by its type, cut to `limit` characters; with `last`, only its last line with text (a compiler's output ends
    with its error)."""
    text = str(problem)
    if last:
        lines = [line for line in text.splitlines() if line.strip()]
        text = lines[-1] if lines else text
    words = " ".join(text.split())
    if not words and isinstance(problem, BaseException):
        words = type(problem).__name__
    return words if limit is None or len(words) <= limit else words[: limit - 1] + "…"
