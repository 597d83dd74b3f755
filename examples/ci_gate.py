"""A CI gate on docking success from a stored baseline, with JUnit XML for the CI's test view.

What a CI job runs, step by step, through the ``truck-env`` command (``truck_env.cli.main``):

1. once, on the main branch: store the baseline report (``--write-baseline``);
2. on every change: evaluate again on the same cases against it (``--baseline``, McNemar's
   paired test, ``--max-drop``) and with a floor (``--min-success``), writing ``--junit``;
3. read the exit code: 0 passed, 1 a gate failed, 2 the command could not run as asked.

    python examples/ci_gate.py                # 2000 hard cases
    python examples/ci_gate.py --quick        # 200 (what CI runs)

The second gate below sets a floor the cascade does not reach on the hard suite, to show a
failing gate's exit code and JUnit failure.
"""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET
from pathlib import Path

from truck_env.cli import main as truck_env


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer cases (CI)")
    p.add_argument("--out", default="out/ci_gate", help="directory for the baseline and XML")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = ["--suite", "hard", "--episodes", "200" if args.quick else "2000", "--seed", "0"]
    common = ["eval", "--policy", "fuzzy", *suite, "--no-progress"]

    baseline = out / "baseline.json"
    if not baseline.exists():
        assert truck_env([*common, "--write-baseline", str(baseline)]) == 0
    junit = out / "junit.xml"
    code = truck_env([*common, "--baseline", str(baseline), "--max-drop", "0.02",
                      "--junit", str(junit)])  # fmt: skip
    print(f"gate against the baseline: exit {code}")
    assert code == 0, "the same policy on the same cases must pass its own baseline"

    failing = out / "junit-failing.xml"
    code = truck_env([*common, "--baseline", str(baseline), "--min-success", "0.95",
                      "--junit", str(failing)])  # fmt: skip
    print(f"gate with --min-success 0.95: exit {code}")
    assert code == 1
    for case in ET.parse(failing).getroot().iter("testcase"):
        failure = case.find("failure")
        status = "passed" if failure is None else f"failed ({failure.get('type')})"
        print(f"junit: {case.get('name')}: {status}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
