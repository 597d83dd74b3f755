"""Outputs a CI pipeline can trust and inputs that cannot forge a result: label files checked
whole, writes that never replace what is not a regular file and leave nothing after a kill,
outputs written only once a run succeeded, one meaning per exit code, bounded reads, bounded
memory on hostile archives, Markdown that renders as a table and JUnit XML that parses."""

from __future__ import annotations

import copy
import io
import json
import os
import signal
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from truck_env import cli
from truck_env import fileio as files
from truck_env.benchmark import labels as lab
from truck_env.gating import gate as g
from truck_env.reporting.report import format_markdown, md_escape

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = lab.SHIPPED / "hard-2000-seed0-paper-steer-standard.json"
GRID = lab.SHIPPED / "grid-paper-steer-standard.json"


def run_cli(capsys, *args):
    rc = cli.main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def one_line(capsys, *args, rc=2) -> str:
    got, out, err = run_cli(capsys, *args)
    assert got == rc, (got, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# --------------------------------------------------------------------------- labels


@pytest.fixture(scope="module")
def hard_labels():
    return json.loads(SHIPPED.read_text())


def _forge(data, how):
    """The label file's forgeries: each would let a ceiling be claimed that is not true."""
    f = copy.deepcopy(data)
    n = f["suite"]["n"]
    inf = [c["case"] for c in f["cases"] if c["label"] == "infeasible"]
    dock = [c for c in f["cases"] if c["label"] == "dockable"]
    all_dockable = {"dockable": n, "unproven": 0, "infeasible": 0}
    if how == "negative ids":  # case -2000 aliases case 0 through numpy indexing
        for k, i in enumerate(inf):
            f["cases"][i] = dict(dock[k], case=dock[k]["case"] - n)
        f["counts"] = all_dockable
    elif how == "duplicates":
        for k, i in enumerate(inf):
            f["cases"][i] = dict(dock[k])
        f["counts"] = all_dockable
    elif how == "forged counts":
        f["counts"] = all_dockable
    elif how == "unknown label":
        f["cases"][0]["label"] = "dockable?"
    elif how == "id out of range":
        f["cases"][inf[0]]["case"] = 5000
    elif how == "id a bool":
        f["cases"][1]["case"] = True
    elif how == "case not an object":
        f["cases"][3] = 7
    elif how == "no counts":
        del f["counts"]
    elif how == "start one ulp off":
        f["cases"][5]["start"][0] = float(np.nextafter(f["cases"][5]["start"][0], 1e9))
    elif how == "start -0.0":
        f["cases"][6]["start"][3] = -0.0 if f["cases"][6]["start"][3] == 0 else 1e-300
    elif how == "start not numbers":
        f["cases"][7]["start"] = ["1", 2, 3, 4]
    elif how == "case missing":
        f["cases"].pop()
    elif how == "task mode":
        f["task"]["mode"] = "drive"
    elif how == "task extra key":
        f["task"]["deep"] = [[[]]]
    return f


FORGERIES = {
    "negative ids": "case id -2000: allowed an integer in [0, 2000)",
    "duplicates": "case 0 appears twice",
    "forged counts": "differ from the cases' labels {'dockable': 1984, 'unproven': 0, "
    "'infeasible': 16}",
    "unknown label": "case 0: unknown label 'dockable?'",
    "id out of range": "case id 5000: allowed an integer in [0, 2000)",
    "id a bool": "case id True",
    "case not an object": "cases[3] is not an object",
    "no counts": "counts None differ",
    "start one ulp off": "case 5: start",
    "start -0.0": "case 6: start",
    "start not numbers": "case 7: start ['1', 2, 3, 4] is not 4 numbers",
    "case missing": "1999 cases, suite hard/1",
    "task mode": "task mode 'drive'",
    "task extra key": "task keys",
}


def test_the_shipped_label_files_pass_the_whole_check():
    for p in sorted(lab.SHIPPED.glob("*.json")):
        data = lab.load(p)
        assert sum(data["counts"].values()) == data["suite"]["n"], p


@pytest.mark.parametrize("how", list(FORGERIES))
def test_a_forged_label_file_is_refused_by_load_verify_and_eval(how, hard_labels, tmp_path, capsys):
    p = tmp_path / "forged.json"
    p.write_text(json.dumps(_forge(hard_labels, how)))
    with pytest.raises(ValueError) as e:
        lab.load(p)
    assert str(p) in str(e.value) and FORGERIES[how] in str(e.value), e.value
    for args in (
        ["certify", "--verify", str(p)],
        ["eval", "--no-progress", "--suite", "hard", "--episodes", "2000", "--labels", str(p)],
    ):
        msg = one_line(capsys, *args)
        assert msg.startswith(f"truck-env: error: {p}: ") and FORGERIES[how] in msg, msg


def test_a_broken_shipped_label_file_is_refused_not_skipped(tmp_path, monkeypatch, capsys):
    data = json.loads(GRID.read_text())
    data["counts"] = {"dockable": 135, "unproven": 0, "infeasible": 0}
    data["cases"][0]["label"] = "unproven"
    (tmp_path / GRID.name).write_text(lab.dumps(data))
    monkeypatch.setattr(lab, "SHIPPED", tmp_path)
    j = tmp_path / "r.json"
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "grid", "--json", str(j))
    assert str(tmp_path / GRID.name) in msg and "differ from the cases' labels" in msg, msg
    assert not j.exists()
    # A shipped file that is not JSON at all is named too.
    (tmp_path / GRID.name).write_text("{")
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "grid")
    assert str(tmp_path / GRID.name) in msg and "not a JSON label file" in msg, msg


def test_eval_ceiling_comes_from_checked_labels_only(tmp_path, capsys):
    j = tmp_path / "r.json"
    rc, out, err = run_cli(
        capsys, "eval", "--no-progress", "--suite", "hard", "--episodes", "2000", "--labels",
        str(SHIPPED), "--json", str(j),
    )  # fmt: skip
    assert rc == 0, err
    (row,) = json.loads(j.read_text())["ceiling"]["policies"]
    assert row["ceiling"] == 1984 / 2000 and row["dockable"] == 1984


# --------------------------------------------------------------------------- writing


def _special(tmp_path: Path, kind: str) -> Path:
    p = tmp_path / f"target-{kind}"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "symlink":
        (tmp_path / "precious.json").write_text("precious\n")
        p.symlink_to(tmp_path / "precious.json")
    elif kind == "dangling symlink":
        p.symlink_to(tmp_path / "nowhere.json")
    elif kind == "directory":
        p.mkdir()
    elif kind == "device":
        if os.geteuid() == 0:  # a /dev/null of our own: never the machine's
            os.mknod(p, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        else:  # not root: /dev/null itself, which a non-root process could not replace
            p = Path("/dev/null")
    return p


KINDS = ("fifo", "symlink", "dangling symlink", "directory", "device")
FLAGS = ("--json", "--markdown", "--junit", "--write-baseline", "--html")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("flag", FLAGS)
def test_an_output_that_is_not_a_regular_file_is_refused_never_replaced(
    flag, kind, tmp_path, capsys
):
    p = _special(tmp_path, kind)
    before = os.lstat(p)
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "paper", flag, str(p))
    assert str(p) in msg and flag in msg, msg
    after = os.lstat(p)
    assert stat.S_IFMT(after.st_mode) == stat.S_IFMT(before.st_mode)
    assert (after.st_ino, after.st_dev) == (before.st_ino, before.st_dev)
    if kind == "symlink":
        assert (tmp_path / "precious.json").read_text() == "precious\n"


def test_atomic_write_refuses_a_target_that_became_special_while_writing(tmp_path):
    p = tmp_path / "out.json"
    with pytest.raises(OSError, match="FIFO, not replaced"):
        with files.atomic_write(p) as f:
            f.write("x")
            os.mkfifo(p)
    assert [x.name for x in tmp_path.iterdir()] == ["out.json"]  # the FIFO only
    assert stat.S_ISFIFO(os.lstat(p).st_mode)


_KILL = """
import os, signal, sys
from truck_env.fileio import atomic_write
with atomic_write(sys.argv[1]) as f:
    f.write("half")
    f.flush()
    os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.parametrize("existing", [False, True], ids=["new file", "replacing a file"])
def test_a_kill_while_writing_leaves_nothing_behind(existing, tmp_path):
    p = tmp_path / "report.json"
    if existing:
        p.write_text("old\n")
    r = subprocess.run([sys.executable, "-c", _KILL, str(p)], cwd=ROOT)
    assert r.returncode == -signal.SIGKILL
    assert [x.name for x in tmp_path.iterdir()] == (["report.json"] if existing else [])
    if existing:
        assert p.read_text() == "old\n"


def test_atomic_write_without_o_tmpfile_falls_back_to_a_removed_named_file(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "_tmpfile_works", lambda d: False)
    p = tmp_path / "x.json"
    with files.atomic_write(p) as f:
        f.write("new\n")
    assert p.read_text() == "new\n" and [x.name for x in tmp_path.iterdir()] == ["x.json"]
    with pytest.raises(RuntimeError):
        with files.atomic_write(p) as f:
            f.write("half")
            raise RuntimeError
    assert p.read_text() == "new\n" and [x.name for x in tmp_path.iterdir()] == ["x.json"]


def test_new_files_get_the_usual_mode(tmp_path):
    p = tmp_path / "x.json"
    g.write_text_atomic(p, "x", "--json")
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o644 & ~umask


def test_exit_2_writes_nothing(tmp_path, capsys):
    j, m = tmp_path / "j.json", tmp_path / "m.md"
    msg = one_line(
        capsys, "eval", "--no-progress", "--suite", "paper", "--json", str(j), "--markdown",
        str(m), "--junit", "/proc/x",
    )  # fmt: skip
    assert msg == "truck-env: error: --junit: cannot write /proc/x: No such file or directory"
    assert list(tmp_path.iterdir()) == []
    msg = one_line(
        capsys, "eval", "--no-progress", "--suite", "paper", "--json", str(j), "--html",
        "/proc/x.html",
    )  # fmt: skip
    assert "--html: cannot write /proc/x.html" in msg
    assert list(tmp_path.iterdir()) == []


def test_a_failed_gate_never_writes_the_baseline(tmp_path, capsys):
    b = tmp_path / "b.json"
    assert run_cli(capsys, "eval", "--no-progress", "--suite", "paper", "--json", str(b))[0] == 0
    text = b.read_text()
    j = tmp_path / "j.json"
    rc, out, err = run_cli(
        capsys, "eval", "--no-progress", "--suite", "paper", "--baseline", str(b),
        "--write-baseline", str(b), "--json", str(j), "--min-success", "1.01",
    )  # fmt: skip
    assert rc == 2  # --min-success 1.01 is bad input: nothing at all is written
    assert b.read_text() == text and not j.exists()
    # A baseline the run fails against: every case docked in it.
    rc, out, err = run_cli(
        capsys, "eval", "--no-progress", "--suite", "hard", "--episodes", "40", "--json",
        str(tmp_path / "h.json"),
    )  # fmt: skip
    assert rc == 0
    hb = json.loads((tmp_path / "h.json").read_text())
    for r in hb["policies"]:
        r["episodes"] = [dict(e, outcome="docked") for e in r["episodes"]]
    b.write_text(text := json.dumps(hb))
    rc, out, err = run_cli(
        capsys, "eval", "--no-progress", "--suite", "hard", "--episodes", "40", "--baseline",
        str(b), "--write-baseline", str(b), "--json", str(j),
    )  # fmt: skip
    assert rc == 1, err
    assert b.read_text() == text  # the baseline it failed against is kept
    assert j.exists()  # the report that shows why is written
    assert f"not writing --write-baseline {b}: the gate failed" in err
    # A passing run writes it.
    rc, *_ = run_cli(
        capsys, "eval", "--no-progress", "--suite", "hard", "--episodes", "40",
        "--write-baseline", str(b),
    )  # fmt: skip
    assert (
        rc == 0
        and json.loads(b.read_text())["policies"][0]["episodes"] != hb["policies"][0]["episodes"]
    )


# --------------------------------------------------------------------------- exit codes


def test_an_internal_error_is_exit_3_with_one_line(monkeypatch, capsys):
    from truck_env.cli import eval as ev

    def boom(*a, **k):
        raise RuntimeError("something broke\nover two lines")

    monkeypatch.setattr(ev, "evaluate", boom)
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "paper", rc=3)
    assert msg == (
        "truck-env: internal error: RuntimeError: something broke over two lines (run with "
        "--debug for the traceback)"
    )
    rc, out, err = run_cli(capsys, "--debug", "eval", "--no-progress", "--suite", "paper")
    assert rc == 3 and "Traceback" in err and "RuntimeError: something broke" in err


def _fifo(tmp_path):
    p = tmp_path / "fifo"
    os.mkfifo(p)
    return p


@pytest.mark.parametrize(
    "make, what",
    [
        (lambda t: (t / "deep.json", "[" * 100000 + "]" * 100000), "nested deeper than 64"),
        (lambda t: (t / "deep2.json", '{"a":' * 70 + "1" + "}" * 70), "nested deeper than 64"),
        (lambda t: (Path("/dev/zero"), None), "a character device, not a regular file"),
        (lambda t: (Path("/dev/urandom"), None), "a character device, not a regular file"),
        (lambda t: (_fifo(t), None), "a FIFO, not a regular file"),
    ],
    ids=["deep list", "deep object", "/dev/zero", "/dev/urandom", "fifo"],
)
def test_a_hostile_baseline_is_refused_at_once(make, what, tmp_path):
    path, content = make(tmp_path)
    if content is not None:
        path.write_text(content)
    # In a subprocess with a timeout: a FIFO that blocked would hang the test run otherwise.
    r = subprocess.run(
        [sys.executable, "-m", "truck_env.cli", "eval", "--no-progress", "--suite", "paper",
         "--baseline", str(path), "--json", str(tmp_path / "j.json")],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and what in lines[0], r.stderr
    assert not (tmp_path / "j.json").exists()


def test_a_large_baseline_is_refused_before_it_is_read(tmp_path, monkeypatch):
    p = tmp_path / "big.json"
    p.write_text(" " * 2000)
    monkeypatch.setattr(g, "MAX_BASELINE_BYTES", 1000)
    with pytest.raises(g.BaselineError, match=f"baseline {p}: 2000 bytes, limit 1000"):
        g.load_baseline(p)


def test_a_baseline_with_two_entries_for_one_policy_and_dynamics_is_refused(tmp_path, capsys):
    b = tmp_path / "b.json"
    assert run_cli(capsys, "eval", "--no-progress", "--suite", "paper", "--json", str(b))[0] == 0
    rep = json.loads(b.read_text())
    rep["policies"] = rep["policies"] * 2
    b.write_text(json.dumps(rep))
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "paper", "--baseline", str(b))
    assert msg == (
        f"truck-env: error: baseline {b}: policies[1]: a second entry for fuzzy (paper); each "
        "(policy, dynamics) must appear once"
    )


@pytest.mark.parametrize(
    "content, what",
    [
        ("a = " + "[" * 100000 + "]" * 100000 + "\n", "nested deeper than 64 levels"),
        ("a = " + "[" * 70 + "]" * 70 + "\n", "nested deeper than 64 levels"),
        (None, "hyperparams.n_steps must be an integer >= 1, got -5"),
        ("FIFO", "a FIFO, not a regular file"),
    ],
    ids=["deep", "70 levels", "negative n_steps", "fifo"],
)
def test_a_hostile_training_config_is_exit_2(content, what, tmp_path, capsys):
    p = tmp_path / "c.toml"
    if content is None:
        src = (ROOT / "baselines/configs/ppo_setpoint_paper.toml").read_text()
        assert "\nn_steps = " in src
        lines = [
            "n_steps = -5" if line.startswith("n_steps =") else line for line in src.splitlines()
        ]
        p.write_text("\n".join(lines) + "\n")
    elif content == "FIFO":
        os.mkfifo(p)
    else:
        p.write_text(content)
    msg = one_line(capsys, "train", str(p), "--timesteps", "10", "--out", str(tmp_path / "run"))
    assert str(p) in msg and what in msg, msg
    assert not (tmp_path / "run").exists()


def test_a_suite_file_and_an_fll_file_are_read_bounded(tmp_path, capsys):
    fifo = _fifo(tmp_path)
    msg = one_line(capsys, "eval", "--no-progress", "--suite-file", str(fifo))
    assert f"cannot read suite file {fifo}: a FIFO, not a regular file" in msg
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    msg = one_line(capsys, "eval", "--no-progress", "--suite-file", str(deep))
    assert str(deep) in msg and "nested too deeply" in msg
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "paper", "--fll-t", str(fifo))
    assert f"{fifo}: not a regular file" in msg
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "paper", "--model", str(fifo))
    assert msg == f"truck-env: error: model file {fifo}: not a regular file"


# --------------------------------------------------------------------------- safe-load


def _safe_zip(path: Path, manifest: dict | None, pth: bytes) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        if manifest is not None:
            z.writestr("manifest.json", json.dumps(manifest))
        z.writestr("policy.pth", pth)
    return path


def _torch_bytes(state) -> bytes:
    import torch

    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


MANIFEST = {"format": "truck-env/safe-model/1", "algo": "PPO", "mode": "setpoint"}


@pytest.mark.parametrize(
    "decl, what",
    [
        ({"net_arch": [100000, 100000]}, "allowed at most 16 layers of at most 4096 units"),
        ({"net_arch": [8] * 17}, "allowed at most 16 layers"),
        ({"net_arch": {"pi": [64], "vf": [5000]}}, "at most 4096 units"),
        ({"net_arch": [4096] * 3}, "weights (limit 16777216)"),
        ({"algo": "SAC", "n_critics": 1000}, "invalid n_critics 1000: allowed an integer in"),
    ],
    ids=["huge", "deep", "huge head", "too many weights", "critics"],
)
def test_declared_architectures_are_capped_before_building(decl, what, tmp_path, capsys):
    import torch

    p = _safe_zip(tmp_path / "m.zip", {**MANIFEST, **decl}, _torch_bytes({"w": torch.zeros(2)}))
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "paper", "--safe-load", "--model",
                   str(p))  # fmt: skip
    assert f"{p}: refused under --safe-load" in msg and what in msg, msg
    with pytest.raises(SystemExit) as e:  # argparse's usage error
        cli.main(["eval", "--safe-load", "--algo", "PPO", "--net-arch", "5000,5000"])
    assert e.value.code == 2
    msg = capsys.readouterr().err.strip().splitlines()[-1]
    assert msg.endswith("argument --net-arch: '5000,5000': allowed at most 16 layers of at most "
                        "4096 units"), msg  # fmt: skip


_BOMB = """
import resource, sys
import torch, stable_baselines3  # noqa: F401 - imported before the baseline is taken
from truck_env.benchmark.safe_load import load_safe
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:
    load_safe(sys.argv[1])
except ValueError as e:
    print("refused:", e)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print("growth_kb", after - before)
"""


def test_a_deflated_tensor_inside_policy_pth_is_refused_with_bounded_memory(tmp_path):
    import torch

    # policy.pth is torch's own zip: rewrite its tensor entry deflated, 1.15 GB of zeros in a
    # few KB, the pickle claiming 4 floats.
    inner = zipfile.ZipFile(io.BytesIO(_torch_bytes({"w": torch.zeros(4)})))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for info in inner.infolist():
            if info.filename.endswith("/data/0"):
                z.writestr(info.filename, bytes(1150 * 2**20), zipfile.ZIP_DEFLATED, 9)
            else:
                z.writestr(info, inner.read(info.filename))
    p = _safe_zip(tmp_path / "bomb.zip", MANIFEST, out.getvalue())
    assert p.stat().st_size < 8000
    r = subprocess.run([sys.executable, "-c", _BOMB, str(p)], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "policy.pth entry" in r.stdout and "is compressed" in r.stdout, r.stdout
    growth_kb = int(r.stdout.split("growth_kb")[1])
    assert growth_kb < 64 * 1024, r.stdout  # the unrefused archive reached 1.15 GB


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_model_that_is_not_a_regular_file_is_refused(kind, tmp_path, capsys):
    p = tmp_path / "m.zip"
    if kind == "fifo":
        os.mkfifo(p)
    else:
        p = Path("/dev/zero")
    msg = one_line(capsys, "eval", "--no-progress", "--suite", "paper", "--safe-load", "--algo",
                   "PPO", "--model", str(p))  # fmt: skip
    assert f"{p}: refused under --safe-load: not a regular file" in msg


# --------------------------------------------------------------------------- Markdown, JUnit


HOSTILE = ["a|b", "line\nbreak", "<script>alert(1)</script>", "<img src=x onerror=alert(1)>",
           "back\\slash|", "amp &amp; <b>bold</b>"]  # fmt: skip


def _hostile_report(names):
    from truck_env.benchmark.resolve import resolve_policies
    from truck_env.benchmark.runner import evaluate
    from truck_env.benchmark.suites import make_suite

    pols = []
    for name in names:
        (p,) = resolve_policies(["flc-t"])
        p.name = name
        pols.append(p)
    return evaluate(pols, make_suite("paper"), progress=False)


def _md():
    """markdown-it-py's GFM-like preset (tables, strikethrough, raw HTML allowed as GitHub
    allows it); linkify off: it needs linkify-it-py and changes no table."""
    from markdown_it import MarkdownIt

    return MarkdownIt("gfm-like", {"linkify": False})


def _tables(md: str):
    tokens = _md().parse(md)
    tables, row, cur = [], None, None
    inline_html = []
    for t in tokens:
        if t.type == "table_open":
            cur = []
        elif t.type == "tr_open":
            row = []
        elif t.type == "inline" and row is not None:
            row.append(t.content)
        elif t.type == "tr_close":
            cur.append(row)
            row = None
        elif t.type == "table_close":
            tables.append(cur)
        if t.type in ("html_block", "html_inline"):
            inline_html.append(t.content)
        for c in t.children or []:
            if c.type == "html_inline":
                inline_html.append(c.content)
    return tables, inline_html


def test_the_markdown_report_renders_as_tables_with_hostile_names():
    rep = _hostile_report(HOSTILE)
    md = format_markdown(rep)
    tables, html_parts = _tables(md)
    main, cases = tables
    assert len(main) == 1 + len(HOSTILE)  # header + one row per policy
    assert all(len(r) == 14 for r in main), [len(r) for r in main]
    assert main[0][9:11] == ["|x| final", "|alpha| final"]
    # Unescaped, as the report used to write it, the header row has 18 cells to the
    # delimiter row's 14, and GFM shows no table at all.
    raw = md.replace("\\|x\\| final", "|x| final").replace("\\|alpha\\| final", "|alpha| final")
    assert len(_tables(raw)[0]) == 1  # only the cases table is left
    assert len(cases) == 1 + 3 and all(len(r) == 5 for r in cases)
    # The only raw HTML is the report's own collapsible block.
    assert all(h.strip() in ("<details><summary>3 cases (x, y, alpha, beta)</summary>",
                             "</details>") for h in html_parts), html_parts  # fmt: skip
    html = _md().render(md)
    assert "<script" not in html and "<img" not in html and "<b>" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert ">|x| final</th>" in html and "<td>a|b</td>" in html
    assert "<td>line break</td>" in html and "<td>back\\slash|</td>" in html
    assert "<td>amp &amp;amp; &lt;b&gt;bold&lt;/b&gt;</td>" in html


def test_the_job_summary_renders_with_the_gate_table(tmp_path):
    rep = _hostile_report(HOSTILE[:3])
    from truck_env.reporting.report import public_report

    pub = public_report(rep)
    res = g.gate(pub, pub, path=str(tmp_path / "b|<i>.json"))
    md = g.summary_markdown(rep, res, ["regression: a|b <script>x</script>"])
    tables, html_parts = _tables(md)
    main, cases, gate_table = tables
    assert len(gate_table) == 4 and all(len(r) == 9 for r in gate_table)
    # The cells' source after GFM's table split (which unescapes the pipes).
    assert [r[0] for r in gate_table[1:]] == [md_escape(n).replace("\\|", "|") for n in HOSTILE[:3]]
    assert len(html_parts) == 2  # <details>, </details>
    assert "<script" not in md and "<i>" not in md


def test_md_escape_keeps_plain_text_and_renders_back():
    assert md_escape("fuzzy (paper)") == "fuzzy (paper)"
    for name in HOSTILE:
        html = _md().render(f"| h |\n|---|\n| {md_escape(name)} |\n")
        cell = html.split("<td>")[1].split("</td>")[0]
        want = name.replace("\n", " ")
        for a, b in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;")):
            want = want.replace(a, b)
        assert cell == want, (name, cell)


def test_junit_xml_is_valid_with_control_characters_in_names():
    import xml.etree.ElementTree as ET

    from junitparser import JUnitXml

    names = ["bell\x07name", "nul\x00|esc\x1b", "ok", "lone\ud800surrogate", "ff\ufffe"]
    rep = _hostile_report(names)
    from truck_env.reporting.report import public_report

    pub = public_report(rep)
    failures = g.failure_reasons(pub, None, 1.01)  # every entry fails the min-success gate
    xml = g.junit_xml(pub, failures)
    xml.encode("utf-8")  # no lone surrogate left
    root = ET.fromstring(xml)  # well-formed XML 1.0
    # The structure JUnit consumers (and the Jenkins/Ant JUnit schema) expect.
    assert root.tag == "testsuites"
    (ts,) = root
    assert ts.tag == "testsuite"
    for k in ("name", "tests", "failures", "errors", "skipped"):
        assert k in ts.attrib
    cases = ts.findall("testcase")
    assert int(ts.get("tests")) == len(cases) == len(names)
    assert int(ts.get("failures")) == sum(1 for c in cases if c.find("failure") is not None)
    for c in cases:
        assert set(c.attrib) == {"name", "classname"}
        f = c.find("failure")
        assert f is not None and {"message", "type"} <= set(f.attrib)
    assert [c.get("name") for c in cases] == [
        "bell\\x07name (paper)", "nul\\x00|esc\\x1b (paper)", "ok (paper)",
        "lone\\ud800surrogate (paper)", "ff\\ufffe (paper)",
    ]  # fmt: skip
    suites = list(JUnitXml.fromstring(xml))
    assert [tc.name for tc in suites[0]] == [c.get("name") for c in cases]


# --------------------------------------------------------------------------- the docs


def test_every_case_has_a_row_in_the_reliability_table():
    text = (ROOT / "docs/reliability.md").read_text()
    # The rows render in the docs' two-column bad-input table (header + its rows).
    (table,), _ = _tables(text)
    assert table[0] == ["input", "what happens"] and len(table) >= 19
    assert all(len(r) == 2 for r in table), [r for r in table if len(r) != 2]
    for needle in ("negative", "counts", "symlink", "FIFO", "/dev/zero", "O_TMPFILE",
                   "--write-baseline", "exit 3", "nested", "n_steps", "net_arch", "policy.pth",
                   "Markdown", "JUnit"):  # fmt: skip
        assert needle in text, needle


@pytest.mark.parametrize("kind", ["fifo", "symlink", "device"])
def test_certify_out_that_is_not_a_regular_file_is_refused(kind, tmp_path, capsys):
    p = _special(tmp_path, kind)
    before = os.lstat(p)
    msg = one_line(capsys, "certify", "--suite", "paper", "--out", str(p))
    assert msg.startswith(f"truck-env: error: --out: {p} exists and is a"), msg
    assert stat.S_IFMT(os.lstat(p).st_mode) == stat.S_IFMT(before.st_mode)
