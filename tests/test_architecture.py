"""The house rules of the code (docs/architecture.md): the dependency contracts of
``pyproject.toml`` (import-linter), and no long file without the reason in its docstring."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("flightstack", "sitl", "tools")
MAX_LINES = 400
LONG_REASON = "Why this file is long:"


def test_the_dependency_contracts_hold(capsys, monkeypatch):
    """Layers sitl > tools > flightstack, pure controllers, sensor models that reach the stack only
    over MAVLink, no import circles: each contract of
    ``[tool.importlinter]`` in pyproject.toml is kept (an import that breaks one fails here, and
    import-linter's report names it)."""
    from importlinter.cli import EXIT_STATUS_SUCCESS, lint_imports
    monkeypatch.chdir(ROOT)
    status = lint_imports(config_filename=str(ROOT / "pyproject.toml"), cache_dir=None, no_logo=True)
    report = capsys.readouterr().out
    assert "Contracts: 4 kept, 0 broken." in report and status == EXIT_STATUS_SUCCESS, report


@pytest.mark.parametrize("path", sorted(p.relative_to(ROOT) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")),
                         ids=str)
def test_a_long_file_says_why(path):
    """A file of the three packages over 400 lines gives the reason in its docstring."""
    text = (ROOT / path).read_text()
    n = text.count("\n")
    if n > MAX_LINES:
        doc = ast.get_docstring(ast.parse(text)) or ""
        assert LONG_REASON in doc, f"{path}: {n} lines and no '{LONG_REASON}' in its docstring"


def _imports(path: Path):
    """(module, names) of every ``from module import names`` and ``import module`` of a file."""
    for node in ast.walk(ast.parse((ROOT / path).read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.module, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, []


_SOURCES = sorted(p.relative_to(ROOT) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def test_the_dialect_comes_from_the_protocol_module_only():
    """pymavlink's dialect is imported by ``flightstack/mavlink/protocol.py`` alone; every other
    module takes it from there (not re-exported by the socket module)."""
    bad = []
    for path in _SOURCES:
        for module, names in _imports(path):
            if module.startswith("pymavlink.dialects") and str(path) != "flightstack/mavlink/protocol.py":
                bad.append(f"{path}: imports {module}")
            if module == "flightstack.mavlink.udp" and "mavlink" in names:
                bad.append(f"{path}: the dialect from flightstack.mavlink.udp")
    assert not bad, bad


def test_the_law_names_are_written_once():
    """The controller-file names of the laws appear as string literals only in
    ``flightstack/control/laws.py`` (everything else asks ``Law`` / ``LAW_NAMES``)."""
    names = {"ndi-smc", "indi-smc", "indi"}
    bad = []
    for path in _SOURCES:
        if str(path) == "flightstack/control/laws.py":
            continue
        for node in ast.walk(ast.parse((ROOT / path).read_text())):
            if isinstance(node, ast.Constant) and node.value in names:
                bad.append(f"{path}:{node.lineno}: {node.value!r}")
    assert not bad, bad


#: the arrays that carry a named layout, by the names the code gives them, and the layout's names:
#: every element of one is indexed by those names (a literal offset from a named start is the
#: element of a named field, as ``x[_Q + 1]``, the quaternion's x)
_VECTORS = {
    "x": "the plant state, sitl.vehicle X_*", "xt": "the plant state, sitl.vehicle X_*",
    "dx": "its derivative, sitl.vehicle X_*", "k1": "its derivative", "k2": "its derivative",
    "k3": "its derivative", "k4": "its derivative", "scratch": "sitl.vehicle SCRATCH_*",
    "plant_out": "sitl.vehicle.advance's output OUT_*", "imu": "the IMU sample, flightstack.mavlink.messages IMU_*",
    "meas": "the measurement, MEAS_*", "sp": "the setpoint, SP_*", "ctrl_out": "the controller output, OUTPUT_FIELDS",
    "output": "the controller output, OUTPUT_FIELDS", "row": "a history or log row, HISTORY_LAYOUT / LOG_COLUMNS",
}
#: tables (rows by tick, by position; columns by a named layout)
_TABLES = {"X": "plant states, X_*", "X_cmd": "plant states, X_*", "setpoints": "setpoints, SP_*",
           "hist": "the plant history, HISTORY_LAYOUT", "log": "the in-process log, LOG_COLUMNS"}
#: names that carry a layout in one file only
_VECTORS_OF = {"sitl/vehicle.py": {"out": "advance's output OUT_*"},
               "sitl/plant_history.py": {"out": "advance's output OUT_*"}}


def _hand_numbered(index) -> bool:
    """An index with an integer literal and no module constant (an upper-case name) in it."""
    nodes = list(ast.walk(index))
    literal = any(isinstance(n, ast.Constant) and type(n.value) is int for n in nodes)
    named = any(isinstance(n, ast.Name) and n.id.strip("_").isupper() for n in nodes)
    return literal and not named


def test_layouts_are_indexed_by_name():
    """No hand-numbered index into an array with a named layout (the plant state and its
    derivative, ``advance``'s output, the IMU sample, the measurement, the setpoint, the controller
    output, the history and log rows) in ``flightstack`` and ``sitl``: ``x[X_ROTOR_SPEEDS]``, not
    ``x[13:17]``."""
    bad = []
    for path in _SOURCES:
        if path.parts[0] == "tools":        # the analysis holds no such arrays (its x, X are data)
            continue
        vectors = {**_VECTORS, **_VECTORS_OF.get(str(path), {})}
        for node in ast.walk(ast.parse((ROOT / path).read_text())):
            if not isinstance(node, ast.Subscript):
                continue
            v = node.value
            name = v.id if isinstance(v, ast.Name) else v.attr if isinstance(v, ast.Attribute) else None
            if name in vectors and _hand_numbered(node.slice):
                bad.append(f"{path}:{node.lineno}: {ast.unparse(node)} ({vectors[name]})")
            elif name in _TABLES and isinstance(node.slice, ast.Tuple) \
                    and any(_hand_numbered(e) for e in node.slice.elts[1:]):
                bad.append(f"{path}:{node.lineno}: {ast.unparse(node)} ({_TABLES[name]})")
    assert not bad, bad
