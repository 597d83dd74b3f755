"""The HTML report of `truck-env eval --html`: written atomically, refused early on a bad path,
autoescaped, self-contained, and opened in a real browser (headless Debian Chromium through
selenium and the system chromedriver) to check that it renders, shows the table's numbers, logs
no console error and loads every image.

Selenium rather than Chromium's own --headless --dump-dom/--screenshot: it hands back the
console as structured entries (goog:loggingPrefs) instead of lines to pick out of Chromium's
--enable-logging stderr, it can ask the page itself (img.complete, naturalWidth, SVG boxes,
the resource timing entries), and one browser serves every page. The system chromedriver comes
from the same Debian source package as chromium, so their versions always match, and nothing
is downloaded (SE_OFFLINE).

Chromium, chromedriver and selenium are dev requirements (`.ci/run` installs the first two
from apt): a missing one fails these tests, except where TRUCK_ENV_NO_DEV_EXTRAS=1 is set,
where they are skipped with the reason.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from truck_env import cli
from truck_env.benchmark import OUTCOMES, evaluate, make_suite, resolve_policies

NO_DEV_EXTRAS = os.environ.get("TRUCK_ENV_NO_DEV_EXTRAS") == "1"
CAP = 24  # truck_env.reporting.html.GALLERY_CAP


def need(what: str, how: str):
    if NO_DEV_EXTRAS:
        pytest.skip(f"{what} not available (TRUCK_ENV_NO_DEV_EXTRAS=1): {how}")
    pytest.fail(f"{what} not available: {how}", pytrace=False)


def html_module():
    try:
        import jinja2  # noqa: F401
        import matplotlib  # noqa: F401
    except ImportError:
        need("jinja2 and matplotlib", "pip install 'truck-env[html]' (in the dev extra)")
    from truck_env.reporting import html

    return html


# The reports the browser opens: a grid suite (every case docks: an empty gallery), the
# paper suite under both dynamics (the paper's figures), a grid run with strict tolerance
# (two failures) and a hard run with more failures than the gallery shows.
RUNS = {
    "grid": ["--suite", "grid", "--policy", "fuzzy", "--policy", "flc-t"],
    "paper": ["--suite", "paper", "--policy", "fuzzy", "--policy", "flc-t", "--dynamics", "both"],
    "grid-strict": ["--suite", "grid", "--policy", "fuzzy", "--policy", "flc-t",
                    "--tolerance", "strict"],
    "hard": ["--suite", "hard", "--episodes", "200", "--policy", "fuzzy", "--policy", "flc-t"],
}  # fmt: skip


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """name -> (HTML path, JSON report), made through the CLI."""
    html_module()
    d = tmp_path_factory.mktemp("html")
    out = {}
    for name, args in RUNS.items():
        h, j = d / f"{name}.html", d / f"{name}.json"
        rc = cli.main(["eval", "--no-progress", *args, "--html", str(h), "--json", str(j)])
        assert rc == 0
        out[name] = (h, json.loads(j.read_text()))
    return out


@pytest.fixture(scope="module")
def browser():
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        need("selenium", "pip install selenium (in the dev extra)")
    chromium = shutil.which("chromium")
    driver_path = shutil.which("chromedriver")
    if not chromium or not driver_path:
        need(
            "chromium / chromedriver",
            "apt-get install chromium chromium-driver (.ci/run installs them)",
        )
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--hide-scrollbars",
        "--window-size=1280,1000",
        "--force-device-scale-factor=1",
    ):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SE_OFFLINE", "true")  # Selenium Manager must not try to download anything
        drv = webdriver.Chrome(service=Service(driver_path), options=opts)
    yield drv
    drv.quit()


def failed(rep) -> list[tuple[str, str, int, str]]:
    return [
        (r["name"], r["dynamics"], e["case"], e["outcome"])
        for r in rep["policies"]
        for e in r["episodes"]
        if e["outcome"] != "docked"
    ]


def expected_images(rep) -> int:
    n = rep["suite"]["n"]
    figs = n * len(rep["config"]["dynamics"]) if n <= 12 else len(rep["policies"])
    return figs + min(CAP, len(failed(rep)))


def screenshot_stats(png: bytes) -> tuple[int, float, tuple[int, int]]:
    from PIL import Image

    im = Image.open(io.BytesIO(png)).convert("RGB")
    colours = im.getcolors(maxcolors=1 << 24)
    white = sum(c for c, rgb in colours if min(rgb) >= 250)
    return len(colours), 1 - white / (im.width * im.height), im.size


@pytest.mark.parametrize("name", list(RUNS))
def test_report_renders_in_headless_chromium(browser, reports, name):
    from selenium.webdriver.common.by import By

    path, rep = reports[name]
    browser.get_log("browser")  # drop what earlier pages logged
    t0 = time.perf_counter()
    browser.get(path.as_uri())
    assert browser.title == f"truck-env eval: {rep['suite']['name']}"

    # No console errors (nor warnings).
    logs = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert logs == []

    # Self-contained: nothing fetched, every reference a data: URI.
    refs = browser.execute_script(
        "return [...document.querySelectorAll('[src],[href]')]"
        ".map(e => e.getAttribute('src') || e.getAttribute('href'))"
    )
    assert refs and all(r.startswith("data:") for r in refs), [r[:40] for r in refs]
    fetched = browser.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
    )
    assert all(u.startswith("data:") for u in fetched), fetched
    assert browser.find_elements(By.TAG_NAME, "script") == []

    # Every image loaded and has a size on the page; every inline SVG has a size.
    imgs = browser.execute_script(
        "return [...document.images].map(i => [i.complete, i.naturalWidth, i.naturalHeight,"
        " i.getBoundingClientRect().width, i.getBoundingClientRect().height])"
    )
    assert len(imgs) == expected_images(rep)
    for complete, nw, nh, w, h in imgs:
        assert complete and nw > 0 and nh > 0, (complete, nw, nh)
        assert w > 100 and h > 100, (w, h)
    svgs = browser.execute_script(
        "return [...document.querySelectorAll('svg')].map(s => {"
        " const r = s.getBoundingClientRect(); return [r.width, r.height]; })"
    )
    assert len(svgs) == len(rep["policies"])  # one interval bar per summary row
    assert all(w > 0 and h > 0 for w, h in svgs), svgs

    # The summary table's numbers, formatted as in the text table.
    rows = [
        [td.text for td in tr.find_elements(By.TAG_NAME, "td")]
        for tr in browser.find_elements(By.CSS_SELECTOR, "#summary tbody tr")
    ]
    assert len(rows) == len(rep["policies"])
    for cells, r in zip(rows, rep["policies"], strict=True):
        m = r["metrics"]
        lo, hi = m["success_ci95"]
        c = m["outcome_counts"]
        rate, ci = f"{m['success_rate']:.3f}", f"[{lo:.3f}, {hi:.3f}]"
        assert cells[:4] == [r["name"], r["dynamics"], rate, ci]
        assert cells[5:10] == [str(c[o]) for o in OUTCOMES]
    comps = [
        [td.text for td in tr.find_elements(By.TAG_NAME, "td")]
        for tr in browser.find_elements(By.CSS_SELECTOR, "#comparisons tbody tr")
    ]
    assert len(comps) == len(rep["comparisons"]) == len(rep["config"]["dynamics"])
    for cells, c in zip(comps, rep["comparisons"], strict=True):
        mc = c["mcnemar"]
        assert cells[:3] == [c["policy"], c["baseline"], c["dynamics"]]
        assert cells[5:8] == [str(mc["b"]), str(mc["c"]), f"{mc['p']:.3g}"]

    # The gallery: the failed episodes, at most CAP, each as in the JSON report.
    fails = failed(rep)
    cards = browser.find_elements(By.CSS_SELECTOR, ".card")
    assert len(cards) == min(CAP, len(fails))
    outcome = {(p, d, c): o for p, d, c, o in fails}
    for card in cards:
        key = (card.get_attribute("data-policy"), card.get_attribute("data-dynamics"),
               int(card.get_attribute("data-case")))  # fmt: skip
        assert card.get_attribute("data-outcome") == outcome[key] != "docked"
        assert outcome[key] in card.text
    text = browser.find_element(By.TAG_NAME, "body").text
    if not fails:
        assert "No failed episodes" in text
    else:
        assert f"{len(fails)} failed episode" in text
    if len(fails) > CAP:
        assert f"{len(fails) - CAP} not shown" in text
        # Taken in turn from each result: every policy that failed shows some.
        assert {c.get_attribute("data-policy") for c in cards} == {p for p, *_ in fails}

    # It renders: a full-page screenshot with pictures and tables, not a blank page.
    height = min(browser.execute_script("return document.documentElement.scrollHeight"), 8000)
    metrics = {"width": 1280, "height": height, "deviceScaleFactor": 1, "mobile": False}
    browser.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", metrics)
    try:
        png = browser.get_screenshot_as_png()
    finally:
        browser.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})
    colours, ink, size = screenshot_stats(png)
    assert size == (1280, height), size
    assert colours > 200, colours
    assert ink > 0.05, ink
    print(f"{name}: {len(imgs)} images; opened and checked in {time.perf_counter() - t0:.2f} s")
    if name == "grid-strict" and os.environ.get("TRUCK_ENV_SCREENSHOT"):
        # TRUCK_ENV_SCREENSHOT=docs/img/html_report.png pytest ... remakes the README's image.
        Path(os.environ["TRUCK_ENV_SCREENSHOT"]).write_bytes(png)


def test_paper_suite_has_the_papers_figures(reports):
    path, rep = reports["paper"]
    text = path.read_text()
    assert "The paper&#39;s Figs 9 to 11" in text or "The paper's Figs 9 to 11" in text
    for fig, case in zip(("Fig. 9", "Fig. 10", "Fig. 11"), rep["suite"]["cases"], strict=True):
        for dyn in ("paper", "kinematic"):
            x, y, a, b = (f"{v:g}" for v in case)
            assert f"{fig}: start ({x}, {y}, {a}°, {b}°), {dyn} dynamics" in text


def test_grid_report_has_success_maps(reports):
    text = reports["grid"][0].read_text()
    assert "Success maps" in text
    assert 'alt="outcome map: fuzzy (paper)"' in text and 'alt="outcome map: flc-t (paper)"' in text


# --------------------------------------------------------------------------- without a browser


def run_cli(capsys, *args):
    rc = cli.main(["eval", "--no-progress", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def test_html_path_in_missing_directory_is_refused_before_running(capsys, tmp_path):
    html_module()
    rc, out, err = run_cli(capsys, "--suite", "grid", "--html", str(tmp_path / "no" / "r.html"))
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("truck-env: error: --html ")
    assert str(tmp_path / "no") in lines[0]
    assert out == ""  # refused before the evaluation: no table printed
    rc, out, err = run_cli(capsys, "--suite", "paper", "--html", str(tmp_path))
    assert rc == 2 and "--html" in err and "is a directory" in err and out == ""
    assert list(tmp_path.iterdir()) == []


def test_html_without_jinja2_is_a_one_line_error(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "jinja2", None)
    rc, out, err = run_cli(capsys, "--suite", "paper", "--html", str(tmp_path / "r.html"))
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "truck-env[html]" in err


def test_write_is_atomic(tmp_path, monkeypatch):
    html = html_module()
    rep = evaluate(resolve_policies(["fuzzy"]), make_suite("paper"), progress=False)
    target = tmp_path / "r.html"
    target.write_text("old")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(html.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        html.write_html(rep, target)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.html"]  # the temporary file removed
    monkeypatch.undo()
    assert html.write_html(rep, target) == target
    assert target.read_text().startswith("<!DOCTYPE html>")
    assert [p.name for p in tmp_path.iterdir()] == ["r.html"]
    assert target.stat().st_mode & 0o777 == 0o644


def test_names_are_escaped():
    html = html_module()
    (p,) = resolve_policies(["flc-t"])
    p.name = '<script>alert("x")</script>'
    text = html.render_html(evaluate([p], make_suite("paper"), progress=False), [p])
    assert "<script" not in text
    assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt;" in text


def test_gallery_reruns_match_recorded_paths_and_cap():
    """Without recorded paths the figures come from re-running the failed cases under the
    report's settings (strict, kinematic, 300 steps here): the same pictures as from the
    paths the evaluation recorded."""
    html = html_module()
    pols = resolve_policies(["fuzzy", "flc-t"])
    suite = make_suite("hard", episodes=60, seed=1)
    kw = dict(dynamics=["kinematic"], tolerance="strict", max_steps=300, progress=False)
    plain = evaluate(pols, suite, **kw)
    recorded = evaluate(pols, suite, record_paths=True, **kw)
    n_failed = len(failed(plain))
    assert n_failed > 10

    def images(text):
        return re.findall(r'<img src="(data:image/png;base64,[^"]+)"', text)

    a = html.render_html(plain, pols, gallery_cap=10)
    b = html.render_html(recorded, None, gallery_cap=10)
    assert len(images(a)) == len(plain["policies"]) + 10
    assert images(a) == images(b)
    assert "re-run for this figure ended" not in a
    assert f"{n_failed - 10} not shown" in a
    assert a.count('class="card"') == 10
    # Without policies or paths the cards stay, saying why they have no figure.
    c = html.render_html(plain, None, gallery_cap=3)
    assert c.count('class="card"') == 3 and c.count("no trajectory") == 3
    assert "No trajectories for flc-t, fuzzy" in c
    assert "No trajectories" not in a


def test_importing_evaluation_does_not_import_jinja2_or_matplotlib():
    code = (
        "import sys, truck_env.benchmark, truck_env.reporting, truck_env.reporting.html, "
        "truck_env.cli\n"
        "print(sorted(m for m in ('jinja2', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_template_is_package_data():
    from importlib.resources import files

    # What jinja2.PackageLoader reads, and what the wheel carries (maturin's python-source
    # packs every file of the truck_env package).
    tpl = files("truck_env.reporting").joinpath("templates/report.html.j2")
    assert tpl.is_file() and tpl.read_text().startswith("<!DOCTYPE html>")
