"""The reference page of the controller's tunable values, generated from the one table
(:data:`flightstack.control.tunables.CONTROLLER_VALUES`).

``python -m flightstack.control.tunables_doc > docs/guide/controller-values.md`` writes the
page; ``tests/test_docs.py`` checks that the committed page is this text, so it cannot drift from
the table.
"""
from __future__ import annotations

from flightstack.control.tunables import CONTROLLER_VALUES, REQUIRED, Tunable

__all__ = ["page", "PAGE"]

#: the page's path in the repository
PAGE = "docs/guide/controller-values.md"

_HEAD = """# The controller's tunable values

<!-- Generated from flightstack/control/tunables.py by
     `python -m flightstack.control.tunables_doc > docs/guide/controller-values.md`; do not edit:
     tests/test_docs.py checks that this page is the generated text. -->

Every value of a controller file (`params/controllers/*.yaml`), as its one declaration in
`flightstack/control/tunables.py` holds it: the key in the file, the MAVLink parameters a ground
station reads and sets it by (one per element of an array), the unit, the default when the file
leaves it out ("required": a file must give it; "optional (absent: ...)": without it the
controller uses that), the range a file may give and the range a PARAM_SET may set (a choice is
set by its code, a whole number). The rows are in the order of the MAVLink parameter table (the
flight-stack settings of `params/mavlink_parameters.yaml` follow them). A value "locked in flight"
is refused while armed or in the air. See [Parameters and their files](parameters.md) for the
files themselves.

| YAML key | MAVLink parameters | unit | default | file range | MAVLink range | what it is |
|---|---|---|---|---|---|---|
"""


def _number(v) -> str:
    return f"{v:g}"


def _values(v) -> str:
    return "[" + ", ".join(_number(x) for x in v) + "]" if isinstance(v, (tuple, list)) else str(v)


def _default(t: Tunable) -> str:
    if isinstance(t.default, str) and t.default == REQUIRED:
        return "required"
    if t.default is None:
        return "optional" if t.if_missing is None else f"optional (absent: {_values(t.if_missing)})"
    return f"`{t.default}`" if isinstance(t.default, str) else _values(t.default)


def _file_range(t: Tunable) -> str:
    if t.kind == "choice":
        return ", ".join(f"`{c}`" for c in t.choices)
    lo = "-inf" if t.lo is None else _number(t.lo)
    hi = "inf" if t.hi is None else _number(t.hi)
    return f"[{lo}, {hi}]" + (f", shape {t.shape}" if t.shape else "")


def _mavlink(t: Tunable) -> tuple[str, str]:
    m = t.mavlink
    if m is None:
        return "none (the file only)", ""
    names = ", ".join(f"`{n}`" for n in m.names)
    lo = t.lo if m.lo is None else m.lo
    hi = t.hi if m.hi is None else m.hi
    rng = f"[{_number(lo)}, {_number(hi)}]"
    if t.codes:
        codes = sorted(t.codes.items(), key=lambda kv: kv[1])
        rng += ", the code: " + ", ".join(f"{code} `{name}`" for name, code in codes)
    if m.locked_in_flight:
        rng += ", locked in flight"
    return names, rng


def page() -> str:
    """The page's Markdown text."""
    rows = []
    for t in CONTROLLER_VALUES:
        names, rng = _mavlink(t)
        cells = (f"`{t.key}`", names, t.unit or "-", _default(t), _file_range(t), rng or "-", t.doc)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return _HEAD + "\n".join(rows) + "\n"


if __name__ == "__main__":
    print(page(), end="")
