"""Benchmarking: versioned suites of start states, the ``Policy`` type, the runner, statistics,
reports and plots (``truck-env eval``). Layer: below ``training``, above ``integrations`` and
the core (``docs/architecture.md``); nothing here imports torch or Ray at import time
(``distributed`` imports Ray, so import it yourself).

```python
from truck_env.evaluation import evaluate, format_table, make_suite, resolve_policies
print(format_table(evaluate(resolve_policies(["fuzzy", "flc-t"]), make_suite("grid"))))
```
"""

from truck_env.evaluation.policy import Policy, load_sb3, resolve_policies, sb3_policy
from truck_env.evaluation.report import (
    SCHEMA,
    format_markdown,
    format_table,
    machine,
    machine_info,
    public_report,
)
from truck_env.evaluation.runner import evaluate, run_episodes
from truck_env.evaluation.stats import (
    OUTCOMES,
    compare,
    mcnemar_exact,
    summarize,
    two_proportion_z,
    wilson_interval,
)
from truck_env.evaluation.suites import SUITES, Suite, load_suite_file, make_suite

__all__ = [
    "OUTCOMES",
    "SCHEMA",
    "SUITES",
    "Policy",
    "Suite",
    "compare",
    "evaluate",
    "format_markdown",
    "format_table",
    "load_sb3",
    "load_suite_file",
    "machine",
    "machine_info",
    "make_suite",
    "mcnemar_exact",
    "public_report",
    "resolve_policies",
    "run_episodes",
    "sb3_policy",
    "summarize",
    "two_proportion_z",
    "wilson_interval",
]
