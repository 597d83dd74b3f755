"""CI gating: a run checked against a minimum success rate and a stored baseline report
(``gate``), with the JUnit XML and the job summary a CI reads (``truck-env eval --baseline``,
``--min-success``, ``--junit``). Layer: below ``training``, above ``reporting``
(``docs/architecture.md``).
"""
