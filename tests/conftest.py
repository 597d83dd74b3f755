import importlib.metadata
import importlib.util
import os
import re

import pytest

# Headless pygame for the "human" render mode under test.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


@pytest.fixture(autouse=True)
def _no_github_step_summary(monkeypatch):
    """`truck-env eval` appends to $GITHUB_STEP_SUMMARY; a test run inside a GitHub job must
    not write the tests' reports into the job's summary (tests that check it set their own)."""
    monkeypatch.delenv("GITHUB_STEP_SUMMARY", raising=False)


# tests/clients/ (the clients suite) runs in its own venv through scripts/test-clients, which
# sets TRUCK_ENV_CLIENTS=1; the main run leaves it out (its libraries are not installed here).
collect_ignore = [] if os.environ.get("TRUCK_ENV_CLIENTS") == "1" else ["clients"]

# TRUCK_ENV_NO_DEV_EXTRAS=1 is set only by scripts/test-wheel (the installed wheel on the newest
# Python with numpy >= 2, where pyfuzzylite, which needs numpy < 2, and Ray are not installed).
# There, a test module that imports either at module level is reported as skipped with the
# reason. Anywhere else (the dev venv, CI's ./scripts/test) nothing is skipped: a missing
# import is a collection error.
NO_DEV_EXTRAS = os.environ.get("TRUCK_ENV_NO_DEV_EXTRAS") == "1"
_DEV_ONLY = {"fuzzylite": "pyfuzzylite (dev extra; needs numpy < 2)", "ray": "Ray (ray extra)"}
_TOP_IMPORT = re.compile(r"^(?:import|from)\s+(" + "|".join(_DEV_ONLY) + r")\b", re.M)


def pytest_report_header(config):
    # Where `import truck_env` resolves (found, not imported: the tests import it themselves).
    spec = importlib.util.find_spec("truck_env")
    where = spec.origin if spec else "not found"
    flag = f"TRUCK_ENV_NO_DEV_EXTRAS={NO_DEV_EXTRAS:d}"
    return f"truck_env {where}, numpy {importlib.metadata.version('numpy')}, {flag}"


def _installed(name: str) -> bool:
    spec = importlib.util.find_spec(name)
    return spec is not None and spec.origin is not None  # not a stray namespace directory


def pytest_make_collect_report(collector):
    if not (NO_DEV_EXTRAS and isinstance(collector, pytest.Module)):
        return None
    found = _TOP_IMPORT.findall(collector.path.read_text())
    missing = [m for m in dict.fromkeys(found) if not _installed(m)]
    if not missing:
        return None
    needs = " and ".join(_DEV_ONLY[m] for m in missing)
    reason = f"Skipped: needs {needs}, not installed with TRUCK_ENV_NO_DEV_EXTRAS=1"
    return pytest.CollectReport(collector.nodeid, "skipped", (str(collector.path), 1, reason), [])
