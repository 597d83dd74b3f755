"""Training: the configs' schemas (``schema``), Stable-Baselines3 (``sb3_train``) and RLlib
(``rllib_train``, the ``ray`` extra) agents, Ray Tune sweeps (``ray_tune``) and CMA-ES tuning
of the fuzzy controllers (``fuzzy_cmaes``). Layer: below ``cli`` and ``tools``, above
``gating``, ``reporting`` and ``benchmark`` (``docs/architecture.md``). Import the module you
need: each imports its libraries (SB3, Ray, cma) only when it runs.
"""
