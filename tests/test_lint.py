"""ruff (lint and format) over the whole tree: the suite fails on a finding, so CI does."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("args", [["check", "."], ["format", "--check", "."]], ids=["check", "format"])
def test_ruff(args):
    if (
        shutil.which("ruff") is None
        and subprocess.run([sys.executable, "-m", "ruff", "--version"], capture_output=True).returncode != 0
    ):
        pytest.fail("ruff is missing: install the test extra (pip install -e '.[test]')")
    done = subprocess.run([sys.executable, "-m", "ruff", *args], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def _package_imports(folder):
    """The scanmesh modules the files of a package folder import (relative imports resolved)."""
    import ast

    pkg = ROOT / "src" / "scanmesh"
    found = set()
    for path in (pkg / folder).rglob("*.py"):
        here = path.relative_to(pkg).with_suffix("").parts[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = here[: len(here) - node.level + 1]
                mod = ".".join([*base, *(node.module.split(".") if node.module else [])])
                found.add(mod)
    return found


def test_the_referee_imports_only_the_readers_and_the_tolerances():
    """check is independent of the mesher on purpose: a bug in a stage cannot hide itself."""
    outside = {m for m in _package_imports("referee") if not m.startswith("referee")}
    assert outside <= {"io.load", "io.meshes", "io.axes", "core.tolerances", "errors"}, outside
