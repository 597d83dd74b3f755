"""The package's layers (docs/architecture.md) are enforced by import-linter's ``layers``
contract in pyproject.toml: the tree keeps it, and an upward import or a cycle between layers,
at module level or inside a function, breaks it. Its ``acyclic_siblings`` contract forbids a
cycle anywhere (within one layer too, inside functions too). No module imports another's
private name (``private_imports``, an ``ast`` walk: import-linter sees modules, not names)."""

import ast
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
        lines.append(f"[importlinter:contract:{i}]")
        for key, value in c.items():
            if isinstance(value, list):
                lines.append(f"{key} =\n    " + "\n    ".join(value))
            else:
                lines.append(f"{key} = {value}")
        lines.append("")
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
    assert "2 kept, 0 broken" in r.stdout


@pytest.mark.parametrize(
    ("module", "line", "edge"),
    [
        # an upward import at module level: the core reaching into the CLI
        ("config.py", "from truck_env.cli import main\n", "truck_env.config -> truck_env.cli"),
        # inside a function: the benchmark calling into training (a cycle between the layers)
        (
            "benchmark/stats.py",
            "def _up():\n    from truck_env.training.sb3_train import train\n    return train\n",
            "truck_env.benchmark.stats -> truck_env.training.sb3_train",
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


@pytest.mark.parametrize(
    ("module", "line", "package"),
    [
        # within one layer, inside a function: the training config reaching the trainer
        # that imports it (the layers contract cannot see it)
        (
            "training/schema.py",
            "def _train():\n    from truck_env.training.sb3_train import train\n    return train\n",
            "truck_env.training",
        ),
        # within the benchmark folder: the suites calling the runner that runs them
        (
            "benchmark/suites.py",
            "def _run():\n    from truck_env.benchmark import runner\n    return runner\n",
            "truck_env.benchmark",
        ),
    ],
)
def test_a_cycle_within_one_layer_breaks_the_contract(tmp_path, module, line, package):
    tree = _copy_package(tmp_path)
    path = tree / "truck_env" / module
    path.write_text(path.read_text() + "\n\n" + line)
    r = _lint(tree)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "no import cycle in the package BROKEN" in r.stdout, r.stdout
    assert f"No cycles are allowed in {package}." in r.stdout, r.stdout
    assert "layers: cli > tools" in r.stdout and "KEPT" in r.stdout, r.stdout


def private_imports(root: Path, package: str = "truck_env") -> list[str]:
    """Every private name (a leading underscore, not a dunder) that a module of ``package``
    (under ``root``) imports from another of its modules (``from m import _x``) or reads off
    one it imported (``m._x``), imports inside functions included, as ``"importer: name"``.
    The extension ``_core`` is the package's binding module, not a private name."""

    def module_of(path: Path) -> str:
        parts = list(path.relative_to(root).with_suffix("").parts)
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    def is_module(name: str) -> bool:
        p = root.joinpath(*name.split("."))
        return (
            p.with_suffix(".py").is_file()
            or (p / "__init__.py").is_file()
            or name == f"{package}._core"
        )

    def private(name: str) -> bool:
        return name.startswith("_") and not name.endswith("__") and name != "_core"

    found = []
    for path in sorted((root / package).rglob("*.py")):
        mod = module_of(path)
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        modules: dict[str, str] = {}  # local name -> module of the package
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:  # relative: from the importer's package up
                    up = mod.split(".")[: len(mod.split(".")) - node.level]
                    if path.name == "__init__.py":
                        up = mod.split(".")[: len(mod.split(".")) - node.level + 1]
                    base = ".".join(up + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                if base.split(".")[0] != package:
                    continue
                for a in node.names:
                    if is_module(f"{base}.{a.name}"):
                        modules[a.asname or a.name] = f"{base}.{a.name}"
                    elif private(a.name) and base != mod:
                        found.append(f"{mod}: {base}.{a.name}")
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] == package:
                        modules[a.asname or package] = a.name if a.asname else package
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and private(node.attr):
                chain, v = [], node.value
                while isinstance(v, ast.Attribute):
                    chain.append(v.attr)
                    v = v.value
                if isinstance(v, ast.Name) and v.id in modules:
                    target = ".".join([modules[v.id], *reversed(chain)])
                    if is_module(target) and target != mod:
                        found.append(f"{mod}: {target}.{node.attr}")
    return found


def test_no_private_name_crosses_modules():
    assert private_imports(ROOT) == []


def test_a_private_import_is_reported(tmp_path):
    pkg = tmp_path / "truck_env"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "_core.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("_helper = 1\n\n\ndef _f():\n    return 2\n")
    (pkg / "sub" / "b.py").write_text(
        "from truck_env import _core\n"  # the binding: allowed
        "from truck_env.sub.a import __name__ as n\n"  # a dunder: allowed
        "\n\ndef g():\n"
        "    from truck_env.sub.a import _helper\n"  # inside a function
        "    from . import a\n"
        "    import truck_env.sub.a as m\n"
        "    return _helper, a._f(), m._helper, _core, n\n"
    )
    assert sorted(private_imports(tmp_path)) == [
        "truck_env.sub.b: truck_env.sub.a._f",
        "truck_env.sub.b: truck_env.sub.a._helper",
        "truck_env.sub.b: truck_env.sub.a._helper",
    ]
