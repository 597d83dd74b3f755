"""The clients suite: each library that users plug truck-env into, run from its own
documentation's smallest example. Run by ``scripts/test-clients`` in ``.venv-clients`` (the
main run leaves this folder out: see ``tests/conftest.py``)."""

import os

import pytest

import truck_env  # noqa: F401  (registers truck_env/TruckTrailer-v0)


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Each client writes its logs, models and datasets under the test's own directory."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    os.environ.setdefault("WANDB_MODE", "disabled")
