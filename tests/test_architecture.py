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
    """Layers sitl > tools > flightstack, pure controllers, no import circles: each contract of
    ``[tool.importlinter]`` in pyproject.toml is kept (an import that breaks one fails here, and
    import-linter's report names it)."""
    from importlinter.cli import EXIT_STATUS_SUCCESS, lint_imports
    monkeypatch.chdir(ROOT)
    status = lint_imports(config_filename=str(ROOT / "pyproject.toml"), cache_dir=None, no_logo=True)
    report = capsys.readouterr().out
    assert "Contracts: 3 kept, 0 broken." in report and status == EXIT_STATUS_SUCCESS, report


@pytest.mark.parametrize("path", sorted(p.relative_to(ROOT) for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")),
                         ids=str)
def test_a_long_file_says_why(path):
    """A file of the three packages over 400 lines gives the reason in its docstring."""
    text = (ROOT / path).read_text()
    n = text.count("\n")
    if n > MAX_LINES:
        doc = ast.get_docstring(ast.parse(text)) or ""
        assert LONG_REASON in doc, f"{path}: {n} lines and no '{LONG_REASON}' in its docstring"
