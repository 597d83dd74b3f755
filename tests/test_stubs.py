"""The shipped type stub of the extension names exactly what the extension has."""

import ast
from pathlib import Path

import truck_env
from truck_env import _core

STUB = Path(truck_env.__file__).with_name("_core.pyi")


def _stub_names() -> tuple[set[str], dict[str, set[str]]]:
    tree = ast.parse(STUB.read_text())
    top, classes = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            classes[node.name] = {
                n.name if isinstance(n, ast.FunctionDef) else n.target.id
                for n in node.body
                if isinstance(n, ast.FunctionDef)
                or (isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name))
            }
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
    return top, classes


def test_stub_matches_the_extension():
    top, classes = _stub_names()
    runtime = {n for n in dir(_core) if not n.startswith("_")} | {"__version__"}
    assert set(classes) | top == runtime
    for name, members in classes.items():
        cls = getattr(_core, name)
        public = {m for m in dir(cls) if not m.startswith("_")}
        assert members - {"__init__"} == public, name
