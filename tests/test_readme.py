"""The README is short and its first screen gets a new user from install to a docking
evaluation and a gym.make step; its two set-up commands are the scripts that exist."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_is_short():
    assert len(README.splitlines()) <= 250


def test_first_40_lines_install_evaluate_and_step():
    head = "\n".join(README.splitlines()[:40])
    for needed in ("pip install truck-env", "truck-env eval --policy fuzzy", "gym.make(",
                   "env.step("):  # fmt: skip
        assert needed in head, needed
    assert head.index("pip install") < head.index("truck-env eval") < head.index("gym.make(")


def test_set_up_commands_are_the_scripts():
    for script in ("scripts/run", "scripts/test"):
        assert f"./{script}" in README
        path = ROOT / script
        assert path.is_file() and path.stat().st_mode & 0o111, script


def test_every_docs_link_of_the_readme_exists():
    import re

    for target in re.findall(r"\]\(((?:docs/|CHANGELOG)[^)#]*)", README):
        assert (ROOT / target).exists(), target
