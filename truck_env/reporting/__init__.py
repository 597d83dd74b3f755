"""Reporting: a benchmark report as a plain-text table, Markdown, its public JSON form, a
self-contained HTML page (``html``, needs the ``html`` extra) and plots (``plots``, needs
matplotlib). Layer: below ``gating``, above ``benchmark`` (``docs/architecture.md``); importing
it imports neither Jinja2 nor matplotlib (import ``html`` or ``plots`` yourself).

```python
from truck_env.benchmark import evaluate, make_suite, resolve_policies
from truck_env.reporting import format_table
print(format_table(evaluate(resolve_policies(["fuzzy", "flc-t"]), make_suite("grid"))))
```
"""

from truck_env.benchmark.runner import SCHEMA
from truck_env.reporting.report import (
    format_markdown,
    format_table,
    machine,
    machine_info,
    public_report,
)

__all__ = [
    "SCHEMA",
    "format_markdown",
    "format_table",
    "machine",
    "machine_info",
    "public_report",
]
