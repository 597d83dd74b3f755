"""The documentation site: ``mkdocs build --strict`` passes (no broken link, no missing page, no
warning), the API reference covers every public name of ``truck_env`` and the command-line page
every subcommand's current ``--help``, and the built site renders in headless Chromium (the home
and environment pages: no console errors, every image loads), served over HTTP as a reader gets
it. MkDocs and its plugins are the docs extra (in dev); selenium, Chromium and chromedriver as
for tests/test_html_report.py. Without them the tests fail, except where
TRUCK_ENV_NO_DEV_EXTRAS=1 is set (the wheel job), where they are skipped with the reason."""

from __future__ import annotations

import functools
import html
import http.server
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import truck_env
from truck_env.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
NO_DEV_EXTRAS = os.environ.get("TRUCK_ENV_NO_DEV_EXTRAS") == "1"


def need(what: str, how: str):
    if NO_DEV_EXTRAS:
        pytest.skip(f"{what} not available (TRUCK_ENV_NO_DEV_EXTRAS=1): {how}")
    pytest.fail(f"{what} not available: {how}")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    for mod in ("mkdocs", "material", "mkdocstrings_handlers.python"):
        if importlib.util.find_spec(mod.split(".")[0]) is None:
            need(mod, "pip install 'truck-env[docs]' (in the dev extra)")
    out = tmp_path_factory.mktemp("site")
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert r.returncode == 0, r.stderr[-4000:]
    assert not re.search(r"^(WARNING|ERROR)", r.stderr, re.M), r.stderr[-4000:]
    return out


def _text(path: Path) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", path.read_text()))


def test_api_reference_covers_every_public_name(site):
    page = (site / "reference" / "api" / "index.html").read_text()
    ids = set(re.findall(r'id="([\w.]+)"', page))
    for name in truck_env.__all__:
        assert f"truck_env.{name}" in ids, name
    assert "truck_env.integrations.sb3_vecenv.TruckTrailerVecEnv" in ids
    assert "truck_env.cli.main" in ids


def test_cli_page_is_every_subcommands_current_help(site):
    text = _text(site / "reference" / "cli" / "index.html")
    os.environ["COLUMNS"] = "100"
    try:
        p = build_parser()
        (sub,) = [a for a in p._actions if hasattr(a, "choices") and isinstance(a.choices, dict)]
        for name, parser in sub.choices.items():
            assert f"truck-env {name}" in text
            for line in parser.format_help().splitlines():
                assert line.strip() in text, (name, line)
    finally:
        del os.environ["COLUMNS"]


def test_generated_pages(site):
    results = _text(site / "results" / "index.html")
    assert "Ceilings and baselines" in results and "Targets (from the runs above)" in results
    assert (site / "img" / "learning_curves.png").stat().st_size > 1000
    assert "Keep a Changelog" in _text(site / "changelog" / "index.html")
    perf = _text(site / "performance" / "index.html")
    assert (ROOT / "docs" / "data" / "bench.txt").read_text().splitlines()[0] in perf


@pytest.fixture(scope="module")
def served(site):
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    handler = functools.partial(Quiet, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    t = threading.Thread(target=httpd.serve_forever, daemon=True)
    t.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


@pytest.fixture(scope="module")
def browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        need("selenium", "pip install selenium (in the dev extra)")
    chromium, driver_path = shutil.which("chromium"), shutil.which("chromedriver")
    if not chromium or not driver_path:
        need("chromium / chromedriver", "apt-get install chromium chromium-driver")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1280,1000"):  # fmt: skip
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SE_OFFLINE", "true")
        drv = webdriver.Chrome(service=Service(driver_path), options=opts)
    yield drv
    drv.quit()


@pytest.mark.parametrize(
    ("page", "heading", "must"),
    [
        ("", "truck-env", ["pip install truck-env", "Where to read on"]),
        ("environment/", "The environment", ["Action Space", "Observation Space", "Rewards",
                                             "Episode End", "Version History"]),
    ],
)  # fmt: skip
def test_page_renders_in_headless_chromium(browser, served, page, heading, must):
    browser.get_log("browser")  # drop what earlier pages logged
    browser.get(f"{served}/{page}")
    browser.execute_async_script(
        "const done = arguments[0];"
        "if (document.readyState === 'complete') done(); else addEventListener('load', done);"
    )
    h1 = browser.execute_script("return document.querySelector('article h1').textContent")
    assert h1.strip().rstrip("¶").strip() == heading
    body = browser.execute_script("return document.querySelector('article').innerText")
    for text in must:
        assert text in body, text
    images = browser.execute_script(
        "return [...document.images].map(i => [i.currentSrc, i.complete, i.naturalWidth])"
    )
    assert images, "no image on the page"
    for src, complete, width in images:
        assert complete and width > 0, f"image did not load: {src}"
    logs = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert logs == []
