"""Training: the configs' schemas (``config``), Stable-Baselines3 (``sb3``) and RLlib
(``rllib``, the ``ray`` extra) agents, Ray Tune sweeps (``sweep``) and CMA-ES tuning of the
fuzzy controllers (``fuzzy_cmaes``). Layer: below ``cli`` and ``tools``, above
``evaluation`` (``docs/architecture.md``). Import the module you need: each imports its
libraries (SB3, Ray, cma) only when it runs.
"""
