"""MkDocs hook: pages generated at build time, so they cannot drift from their source.

- in ``reference/cli.md``, the marker ``<!-- cli-help -->`` becomes every ``truck-env``
  subcommand's ``--help``, from the argparse parsers (``truck_env.cli.examples.cli_markdown``);
- ``changelog.md``: the repository's ``CHANGELOG.md``;
- ``results.md`` and ``img/learning_curves.png``: ``baselines/results/RESULTS.md`` (written by
  ``baselines/run_results.py``) and its figure;
- in ``performance.md``, the marker ``<!-- bench.txt -->`` becomes the output of the last full
  ``truck-env bench`` run, ``docs/data/bench.txt`` (written with ``docs/data/bench.json``).
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]


def on_files(files: Files, config) -> Files:
    results = (ROOT / "baselines" / "results" / "RESULTS.md").read_text()
    results = results.replace("](learning_curves.png)", "](img/learning_curves.png)")
    pages = {
        "changelog.md": (ROOT / "CHANGELOG.md").read_text(),
        "results.md": results,
    }
    for uri, text in pages.items():
        files.append(File.generated(config, uri, content=text))
    png = (ROOT / "baselines" / "results" / "learning_curves.png").read_bytes()
    files.append(File.generated(config, "img/learning_curves.png", content=png))
    return files


def on_page_markdown(markdown: str, page, config, files) -> str:
    if page.file.src_uri == "reference/cli.md":
        from truck_env.cli.examples import cli_markdown

        if "<!-- cli-help -->" not in markdown:
            raise ValueError("reference/cli.md lost its <!-- cli-help --> marker")
        markdown = markdown.replace("<!-- cli-help -->", cli_markdown())
    if page.file.src_uri == "performance.md":
        if "<!-- bench.txt -->" not in markdown:
            raise ValueError("performance.md lost its <!-- bench.txt --> marker")
        bench = (ROOT / "docs" / "data" / "bench.txt").read_text().rstrip()
        markdown = markdown.replace("<!-- bench.txt -->", f"```text\n{bench}\n```")
    return markdown
