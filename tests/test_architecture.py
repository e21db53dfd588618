"""The house rules of the code (docs/architecture.md): the dependency contracts of
``pyproject.toml`` (import-linter), and no long file without the reason in its docstring."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("flightstack", "sitl", "tools")
MAX_LINES = 400
LONG_REASON = "Why this file is long:"
MAX_ATTRIBUTES = 20
LARGE_REASON = "Why this class is large:"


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


def _pure_contract() -> dict:
    import tomllib
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    return next(c for c in contracts if c["name"].startswith("The controllers and the estimators are pure"))


#: what the controllers and estimators may import of the flight stack: each other, and the compiler's settings
_PURE = {"flightstack.control", "flightstack.estimation", "flightstack.frames", "flightstack.jit"}


def test_the_pure_contract_names_every_other_flightstack_module():
    """The controllers and estimators import only each other and ``flightstack.jit`` of the
    flight stack: the forbidden contract of ``pyproject.toml`` names every other top-level module
    and package of ``flightstack`` (a new module is forbidden to them until it is named here)."""
    contract = _pure_contract()
    assert set(contract["source_modules"]) == _PURE - {"flightstack.jit"}
    top = {f"flightstack.{p.stem if p.is_file() else p.name}" for p in (ROOT / "flightstack").iterdir()
           if (p.suffix == ".py" and p.stem != "__init__") or (p.is_dir() and (p / "__init__.py").exists())}
    assert set(contract["forbidden_modules"]) == top - _PURE, sorted(top - _PURE ^ set(contract["forbidden_modules"]))


#: the standard library and third-party modules a pure step function may import (no clock, no I/O)
_PURE_EXTERNAL = {"__future__", "dataclasses", "enum", "functools", "math", "numba", "numpy", "typing"}


def test_the_controllers_read_no_clock_and_do_no_io():
    """``flightstack.control``, ``flightstack.estimation`` and ``flightstack.frames`` import, outside
    the flight stack, only numerics and declarations (no ``time``, ``os``, ``socket``, files,
    ``yaml``): a step is a function of its arrays."""
    bad = []
    for path in _SOURCES:
        if not (str(path).startswith(("flightstack/control/", "flightstack/estimation/"))
                or str(path) == "flightstack/frames.py"):
            continue
        for module, _ in _imports(path):
            if module.split(".")[0] not in _PURE_EXTERNAL | {"flightstack"}:
                bad.append(f"{path}: imports {module}")
    assert not bad, bad


#: the files that draw: a flight's figures and compared flights' (tools), a campaign's summary
#: figures and its rate study's
_FIGURE_FILES = {"tools/figures.py", "sitl/campaign/report.py", "sitl/campaign/rate.py"}


def test_figures_are_drawn_in_the_named_files_only():
    """matplotlib is imported by the three files docs/architecture.md names, no other."""
    bad = [f"{path}: imports {module}" for path in _SOURCES for module, _ in _imports(path)
           if module.split(".")[0] == "matplotlib" and str(path) not in _FIGURE_FILES]
    assert not bad, bad


#: the flight stack's sockets: the two MAVLink endpoints, and the routing-table look-up of an address
_SOCKET_FILES = {"flightstack/mavlink/udp.py", "flightstack/mavlink/tcp.py", "flightstack/runtime.py"}


def test_the_flight_stack_talks_through_its_mavlink_endpoints_only():
    """In ``flightstack`` the socket module is imported by ``MavUdp``'s and ``MavTcp``'s files (and
    ``runtime.local_address_to``, which only asks the routing table): every link's input goes
    through an endpoint, its refusal counters and its input budget."""
    bad = [f"{path}: imports {module}" for path in _SOURCES if path.parts[0] == "flightstack"
           for module, _ in _imports(path) if module in ("socket", "select", "selectors", "asyncio")
           and str(path) not in _SOCKET_FILES]
    assert not bad, bad


def test_the_ground_station_link_changes_the_vehicle_through_the_modes_public_methods():
    """``flightstack.gcs`` touches no private name of the modes or of the vehicle view, and assigns
    no attribute of either (it reads ``VehicleView``, it changes the vehicle by ``Modes`` methods)."""
    bad = []
    for path in _SOURCES:
        if not str(path).startswith("flightstack/gcs/"):
            continue
        tree = ast.parse((ROOT / path).read_text())
        for node in ast.walk(tree):
            if not isinstance(node, ast.Attribute):
                continue
            owner = node.value.attr if isinstance(node.value, ast.Attribute) else \
                node.value.id if isinstance(node.value, ast.Name) else None
            if owner in ("modes", "vehicle") and (node.attr.startswith("_") or isinstance(node.ctx, ast.Store)):
                bad.append(f"{path}:{node.lineno}: {ast.unparse(node)}")
    assert not bad, bad


def test_a_ground_station_command_is_its_registry_entry_and_its_method():
    """Every command of ``flightstack.gcs.commands.COMMANDS`` names a method of
    ``GroundStationLink``; the link keeps no second table of commands."""
    from flightstack.gcs.commands import COMMANDS
    from flightstack.gcs.link import GroundStationLink
    missing = [c.execute for c in COMMANDS.values() if not callable(getattr(GroundStationLink, c.execute, None))]
    assert not missing, missing
    tree = ast.parse((ROOT / "flightstack/gcs/link.py").read_text())
    tables = [ast.unparse(n.targets[0]) for n in tree.body if isinstance(n, ast.Assign) and isinstance(n.value, ast.Dict)
              and any(isinstance(k, ast.Attribute) and k.attr.startswith("MAV_CMD_") for k in n.value.keys)]
    assert not tables, tables


def test_a_sensor_is_a_sensor_model_with_its_schema():
    """Every optional sensor of ``sitl.sensors.suite.OPTIONAL_SENSORS`` has the methods of the
    ``SensorModel`` protocol (``step``, ``prepare``, ``encode``: the plant steps and encodes it by
    that protocol alone) and its own ``SCHEMA`` (its section of a sensors file)."""
    from sitl.sensors.base import SensorModel
    from sitl.sensors.suite import OPTIONAL_SENSORS
    methods = [n for n, v in vars(SensorModel).items() if callable(v) and not n.startswith("_")]
    assert set(methods) == {"step", "prepare", "encode"}, methods
    for name, model in OPTIONAL_SENSORS.items():
        assert all(callable(getattr(model, m, None)) for m in methods), f"{name}: not a SensorModel"
        assert isinstance(model.__dict__.get("SCHEMA"), dict), f"{name}: no SCHEMA of its own"


def test_the_shared_conversions_are_defined_in_frames_only():
    """No module but ``flightstack/frames.py`` defines a function or constant of the name of one of
    its conversions (``quat_to_euler``, ``RPM_TO_RAD_S``, ...): code that shares one calls it."""
    import flightstack.frames as frames
    names = set(frames.__all__)
    bad = []
    for path in _SOURCES:
        if str(path) == "flightstack/frames.py":
            continue
        for node in ast.parse((ROOT / path).read_text()).body:
            defined = [node.name] if isinstance(node, (ast.FunctionDef, ast.ClassDef)) else \
                [ast.unparse(t) for t in node.targets] if isinstance(node, ast.Assign) else []
            bad += [f"{path}:{node.lineno}: {d}" for d in defined if d in names]
    assert not bad, bad


def _table_text_helpers(tree) -> list:
    """(line, what) of the number-to-text idioms ``tools/text.py`` owns: a tuple of values built as
    ``"(" + ", ".join(<each formatted>)``, a missing value written as a literal ``"-"`` branch."""
    dash = lambda n: isinstance(n, ast.Constant) and n.value == "-"
    out = []
    for n in ast.walk(tree):
        left = n.left.values[-1] if isinstance(n, ast.BinOp) and isinstance(n.left, ast.JoinedStr) and n.left.values \
            else getattr(n, "left", None)
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Add) and isinstance(left, ast.Constant) \
                and isinstance(left.value, str) and left.value.endswith("(") and isinstance(n.right, ast.Call) \
                and isinstance(n.right.func, ast.Attribute) and n.right.func.attr == "join" \
                and isinstance(n.right.func.value, ast.Constant) and n.right.func.value.value == ", " \
                and n.right.args and isinstance(n.right.args[0], (ast.GeneratorExp, ast.ListComp)):
            out.append((n.lineno, "a '(a, b, ...)' text built by hand"))
        elif isinstance(n, ast.IfExp) and (dash(n.body) or dash(n.orelse)):
            out.append((n.lineno, "a literal '-' for a missing value"))
        elif isinstance(n, ast.BoolOp) and isinstance(n.op, ast.Or) and dash(n.values[-1]):
            out.append((n.lineno, "a literal '-' for a missing value"))
    return out


def test_numbers_become_table_text_in_one_place():
    """Every table and summary of ``sitl``, ``fsa`` and the API formats numbers and missing values
    with ``tools.text`` (``format_values``, ``MISSING``): no module builds its own ``(a, b, ...)``
    text or writes its own ``"-"``."""
    sources = _SOURCES + sorted(p.relative_to(ROOT) for p in (ROOT / "flightlab").rglob("*.py"))
    bad = [f"{path}:{line}: {what}" for path in sources if str(path) != "tools/text.py"
           and not str(path).startswith("flightstack/")          # the autopilot's own messages (below tools)
           for line, what in _table_text_helpers(ast.parse((ROOT / path).read_text()))]
    assert not bad, bad


def test_the_table_text_check_finds_both_idioms():
    """The check above on a module that has each idiom (so it can fail)."""
    src = 'def f(v):\n    return "(" + ", ".join(str(x) for x in v) + ")"\n' \
          'def g(v):\n    return "-" if v is None else str(v)\n' 'def h(v):\n    return v or "-"\n' \
          'def i(v, n):\n    return f"K_s {n} (" + ", ".join(f"{x:g}" for x in v) + ")"\n' \
          'def j(names):\n    return "one of (" + ", ".join(names) + ")"\n'         # names, not values
    assert sorted(line for line, _ in _table_text_helpers(ast.parse(src))) == [2, 4, 6, 8]


def test_crash_texts_are_written_in_one_place():
    """The plant's crash texts are :mod:`flightstack.mavlink.messages`' ``CRASHED`` and
    ``NOT_FINITE`` (``sitl.world.crash_reason`` composes them, ``is_crash_reason`` reads them): no
    other module writes ``"crashed: ..."``, ``"non-finite ..."`` or tests a reason's prefix itself."""
    bad = []
    for path in _SOURCES:
        if str(path) == "flightstack/mavlink/messages.py":
            continue
        for n in ast.walk(ast.parse((ROOT / path).read_text())):
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and \
                    re.match(r"(crashed: \w|non-finite)", n.value):
                bad.append(f"{path}:{n.lineno}: {n.value!r}")
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "startswith" and \
                    any("crashed" in ast.unparse(a) or "non-finite" in ast.unparse(a) for a in n.args):
                bad.append(f"{path}:{n.lineno}: {ast.unparse(n)}")
    assert not bad, bad


def test_every_crash_of_the_plant_process_reads_as_a_crash():
    """Each crash code's stop reason (the plant process's, no criteria) is a crash for the launcher
    and ``fsa`` (``is_crash_reason``); the other ways a flight ends are not."""
    from flightstack.mavlink.messages import END_OF_FLIGHT, is_crash_reason
    from sitl.world import CRASH_HARD_CONTACT, CRASH_HEIGHT_ERROR, CRASH_NONE, CRASH_NOT_FINITE, CRASH_TILT, crash_reason
    codes = (CRASH_NOT_FINITE, CRASH_TILT, CRASH_HEIGHT_ERROR, CRASH_HARD_CONTACT)
    assert all(is_crash_reason(crash_reason(c)) for c in codes)
    assert all(len(f"{END_OF_FLIGHT} ({crash_reason(c)})".encode()) <= 50 for c in codes)   # one STATUSTEXT
    assert not any(is_crash_reason(r) for r in (crash_reason(CRASH_NONE), None, "end of flight", "signal SIGINT",
                                                "no flight stack", "flight stack silent for 2 s",
                                                "autopilot closed the connection (EOF)"))


def _instance_attributes(cls: ast.ClassDef) -> set:
    """The distinct ``self.X = ...`` targets of a class's methods."""
    return {n.attr for n in ast.walk(cls) if isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store)
            and isinstance(n.value, ast.Name) and n.value.id == "self"}


def test_a_large_class_says_why():
    """A class of the three packages with more than 20 instance attributes gives the reason in its
    docstring (the large classes of issue 19 were split into their parts: PlantProcess, PlantLink,
    MavUdp, Modes, GroundStationLink, FlightLoop)."""
    bad = []
    for path in _SOURCES:
        for node in ast.walk(ast.parse((ROOT / path).read_text())):
            if isinstance(node, ast.ClassDef) and len(_instance_attributes(node)) > MAX_ATTRIBUTES \
                    and LARGE_REASON not in (ast.get_docstring(node) or ""):
                bad.append(f"{path}: {node.name}, {len(_instance_attributes(node))} attributes")
    assert not bad, bad
