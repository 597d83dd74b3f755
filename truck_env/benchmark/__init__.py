"""Benchmarking: versioned suites of start states, the ``Policy`` type and the named policies,
the runner, statistics, robustness and feasibility labels (``truck-env eval``). Layer: below
``reporting``, above ``integrations`` and the core (``docs/architecture.md``); nothing here
imports torch or Ray at import time (``distributed`` imports Ray, so import it yourself).

```python
from truck_env.benchmark import evaluate, make_suite, resolve_policies
from truck_env.reporting import format_table
print(format_table(evaluate(resolve_policies(["fuzzy", "flc-t"]), make_suite("grid"))))
```
"""

from truck_env.benchmark.models import Policy, load_sb3, sb3_policy
from truck_env.benchmark.resolve import resolve_policies
from truck_env.benchmark.runner import SCHEMA, evaluate, run_episodes
from truck_env.benchmark.stats import (
    OUTCOMES,
    compare,
    mcnemar_exact,
    summarize,
    two_proportion_z,
    wilson_interval,
)
from truck_env.benchmark.suites import SUITES, Suite, load_suite_file, make_suite

__all__ = [
    "OUTCOMES",
    "SCHEMA",
    "SUITES",
    "Policy",
    "Suite",
    "compare",
    "evaluate",
    "load_sb3",
    "load_suite_file",
    "make_suite",
    "mcnemar_exact",
    "resolve_policies",
    "run_episodes",
    "sb3_policy",
    "summarize",
    "two_proportion_z",
    "wilson_interval",
]
