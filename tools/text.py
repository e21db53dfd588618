"""Numbers as text, in one place: every table and summary of ``sitl`` and ``fsa`` formats its
numbers with :func:`format_values`."""
from __future__ import annotations

__all__ = ["format_values"]


def format_values(v, digits: int = 3) -> str:
    """A number, a list (or tuple) of numbers or a mapping's values as text: ``digits``
    significant digits, a list as ``(a, b, ...)``, ``-`` for None."""
    if v is None:
        return "-"
    if isinstance(v, dict):
        v = list(v.values())
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(format_values(x, digits) for x in v) + ")"
    return f"{v:.{digits}g}"
