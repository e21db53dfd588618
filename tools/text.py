"""Numbers as text, in one place: every table and summary of ``sitl`` and ``fsa`` formats its
numbers with :func:`format_values` (``tests/test_architecture.py`` refuses a second
``"(" + ", ".join(...)`` or a second missing-value dash elsewhere)."""
from __future__ import annotations

import math

__all__ = ["format_values", "MISSING"]

MISSING = "-"          # a value not measured, not available or not finite


def format_values(v, digits: int = 3, spec: str | None = None) -> str:
    """A number, a list (or tuple) of numbers or a mapping's values as text.

    Parameters
    ----------
    v : number, list, tuple, dict or None
    digits : significant digits (format ``.{digits}g``)
    spec : a format spec used instead of ``digits`` (``".3f"``, ``"g"``, ``"+.2f"``)

    Returns
    -------
    str : a list as ``(a, b, ...)``, :data:`MISSING` for None or a non-finite float.
    """
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return MISSING
    if isinstance(v, dict):
        v = list(v.values())
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(format_values(x, digits, spec) for x in v) + ")"
    return format(v, spec if spec is not None else f".{digits}g")
