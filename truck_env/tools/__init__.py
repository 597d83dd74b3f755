"""Tools behind ``truck-env paper`` (the paper's Figs 9 to 11) and ``truck-env bench`` (step
throughput). Layer: below ``cli``, above ``training`` and everything else
(``docs/architecture.md``).
"""
