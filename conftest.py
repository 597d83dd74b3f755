"""Every code example of README.md and docs/ runs as a test (Sybil).

- ```` ```python ```` blocks run in one namespace per page, in order, in a scratch directory
  that links the repository's ``baselines``, ``examples`` and ``rust_core`` (so the paths the
  docs use resolve and the files they write land nowhere in the tree).
- ```` ```bash ```` blocks run with ``bash -euo pipefail`` in the same directory, the venv's
  ``bin`` first on ``PATH`` (so ``truck-env`` is this package's command), each under a time
  limit.
- A block that needs an extra is marked ``<!-- skip: next if(not HAVE_SB3, reason="...") -->``
  (and so on: ``HAVE_SB3``, ``HAVE_PLOT``, ``HAVE_RAY``, ``HAVE_HTML``, ``HAVE_VIDEO``, set
  below); a block that cannot run in a test at all is marked
  ``<!-- skip: next "the reason" -->``. Other fences (``text``, ``yaml``, ``toml``, ``bibtex``)
  are not code to run.

The runner is a dev requirement; without it (the wheel job runs only ``tests/``) Markdown
files are not collected, and asking for them is an error.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
LINKED = ("baselines", "examples", "rust_core", "scripts")
SHELL_TIMEOUT = 120


def _have(*mods: str) -> bool:
    return all(importlib.util.find_spec(m) is not None for m in mods)


def _sandbox(namespace: dict) -> None:
    d = Path(tempfile.mkdtemp(prefix="truck-env-docs-"))
    for name in LINKED:
        (d / name).symlink_to(ROOT / name)
    namespace["_cwd"] = os.getcwd()
    namespace["_sandbox"] = d
    namespace.update(
        HAVE_SB3=_have("stable_baselines3"),
        HAVE_PLOT=_have("matplotlib"),
        HAVE_RAY=_have("ray"),
        HAVE_HTML=_have("jinja2", "matplotlib"),
        HAVE_VIDEO=_have("moviepy"),
    )
    os.chdir(d)


def _teardown(namespace: dict) -> None:
    os.chdir(namespace["_cwd"])
    subprocess.run(["rm", "-rf", str(namespace["_sandbox"])], check=False)


def _run_shell(example) -> None:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.setdefault("SDL_VIDEODRIVER", "dummy")
    r = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", example.parsed],
        cwd=example.namespace["_sandbox"],
        env=env,
        capture_output=True,
        text=True,
        timeout=SHELL_TIMEOUT,
    )
    if r.returncode != 0:
        raise AssertionError(
            f"shell block exited {r.returncode}\n--- block\n{example.parsed}"
            f"--- stdout\n{r.stdout[-3000:]}--- stderr\n{r.stderr[-3000:]}"
        )


try:
    from sybil import Sybil
    from sybil.parsers.markdown import CodeBlockParser, PythonCodeBlockParser, SkipParser
except ImportError:  # the wheel job: no docs runner

    def pytest_collect_file(file_path, parent):
        if file_path.suffix == ".md":
            import pytest

            raise pytest.UsageError(
                f"{file_path}: the Markdown example runner (sybil, in the dev and docs "
                "extras) is not installed"
            )
        return None

else:
    pytest_collect_file = Sybil(
        parsers=[
            SkipParser(),
            PythonCodeBlockParser(),
            CodeBlockParser(language="bash", evaluator=_run_shell),
        ],
        patterns=["README.md", "*.md"],
        setup=_sandbox,
        teardown=_teardown,
        excludes=["CHANGELOG.md"],
    ).pytest()
