import os

import pytest

# Headless pygame for the "human" render mode under test.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


@pytest.fixture(autouse=True)
def _no_github_step_summary(monkeypatch):
    """`truck-env eval` appends to $GITHUB_STEP_SUMMARY; a test run inside a GitHub job must
    not write the tests' reports into the job's summary (tests that check it set their own)."""
    monkeypatch.delenv("GITHUB_STEP_SUMMARY", raising=False)
