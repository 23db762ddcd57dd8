"""The habits CI keeps (CI runs README's pytest command, so these are CI): ruff clean, mypy clean on the package
in basic mode (pyproject's ``[tool.mypy]``), and an import graph without loops or reach-ins into underscored
names (``scripts/import_graph.py --check``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def test_ruff_is_clean():
    result = _run("-m", "ruff", "check", ".")
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow
def test_mypy_is_clean_on_the_package(tmp_path):
    # the files and the checks come from pyproject.toml; the cache stays out of the work tree
    result = _run("-m", "mypy", "--cache-dir", str(tmp_path / "mypy_cache"))
    assert result.returncode == 0, result.stdout[-20_000:] + result.stderr
    assert "Success: no issues found" in result.stdout


def test_import_graph_has_no_loops_and_no_reach_ins():
    result = _run("scripts/import_graph.py", "--check")
    assert result.returncode == 0, result.stdout
    assert "# package loops: 0" in result.stdout and "# module loops: 0" in result.stdout
    assert "# reach-ins (underscored names from other modules): 0" in result.stdout


def test_import_graph_check_fails_on_a_loop_and_a_reach_in(tmp_path):
    """The check is not vacuous: a package with a loop and a reach-in makes it exit 1."""
    pkg = tmp_path / "robopaint_studio"
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "one.py").write_text("def f():\n    from .two import g\n    return g\n")
    (pkg / "a" / "two.py").write_text("from .one import f\n\n_hidden = 1\n\n\ndef g():\n    return f\n")
    (pkg / "b.py").write_text("from .a.two import _hidden\n")
    result = _run("scripts/import_graph.py", "--check", "--root", str(tmp_path))
    assert result.returncode == 1, result.stdout
    assert "a.one <-> a.two" in result.stdout
    assert "robopaint_studio.b: from robopaint_studio.a.two import _hidden" in result.stdout


@pytest.mark.parametrize("package", ["export", "render", "review", "sample", "splat"])
def test_every_public_name_of_a_lazy_package_resolves(package: str) -> None:
    """These packages import a submodule on first use of one of its names (robopaint_studio.lazy_exports): each
    name they list must come from the submodule their table names, and an unknown name is an AttributeError."""
    import importlib

    module = importlib.import_module(f"robopaint_studio.{package}")
    unresolved = [name for name in module.__all__ if not hasattr(module, name)]
    assert not unresolved, f"robopaint_studio.{package} lists names it cannot give: {unresolved}"
    with pytest.raises(AttributeError, match="no attribute 'not_a_public_name'"):
        module.not_a_public_name  # noqa: B018
