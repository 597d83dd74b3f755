"""The package's layers (docs/architecture.md) are enforced by import-linter's ``layers``
contract in pyproject.toml: the tree keeps it, and an upward import or a cycle between layers,
at module level or inside a function, breaks it."""

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LINT = Path(sys.executable).parent / "lint-imports"


def _copy_package(tmp: Path) -> Path:
    """The package's Python sources (no extension) and its contract, in a scratch tree."""
    shutil.copytree(ROOT / "truck_env", tmp / "truck_env", ignore=shutil.ignore_patterns("*.so"))
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    lines = [f"[importlinter]\nroot_package = {contracts['root_package']}\n"]
    for i, c in enumerate(contracts["contracts"]):
        lines.append(f"[importlinter:contract:{i}]\nname = {c['name']}\ntype = {c['type']}")
        lines.append("containers =\n    " + "\n    ".join(c["containers"]))
        lines.append("layers =\n    " + "\n    ".join(c["layers"]))
        lines.append("ignore_imports =\n    " + "\n    ".join(c["ignore_imports"]) + "\n")
    (tmp / ".importlinter").write_text("\n".join(lines))
    return tmp


def _lint(tree: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(LINT), "--config", str(tree / ".importlinter"), "--no-cache"],
        cwd=tree,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(tree)},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_tree_keeps_its_layers(tmp_path):
    r = _lint(_copy_package(tmp_path))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 kept, 0 broken" in r.stdout


@pytest.mark.parametrize(
    ("module", "line", "edge"),
    [
        # an upward import at module level: the core reaching into the CLI
        ("config.py", "from truck_env.cli import main\n", "truck_env.config -> truck_env.cli"),
        # inside a function: evaluation calling into training (a cycle between the layers)
        (
            "evaluation/stats.py",
            "def _up():\n    from truck_env.training.sb3 import train\n    return train\n",
            "truck_env.evaluation.stats -> truck_env.training.sb3",
        ),
        # between independent siblings of one layer
        ("vector.py", "from truck_env import policies\n", "truck_env.vector -> truck_env.policies"),
    ],
)
def test_a_bad_import_breaks_the_contract(tmp_path, module, line, edge):
    tree = _copy_package(tmp_path)
    path = tree / "truck_env" / module
    path.write_text(path.read_text() + "\n\n" + line)
    r = _lint(tree)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "BROKEN" in r.stdout and edge in r.stdout, r.stdout
