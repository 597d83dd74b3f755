"""The RL Zoo hyperparameter files (hyperparams/*.yml): generated from the training configs,
in the Zoo's format, and the pieces they name from truck_env.training.zoo."""

import importlib
import inspect

import gymnasium as gym
import numpy as np
import pytest
import yaml

import truck_env  # noqa: F401  (registers the env ids)
from truck_env.config import ENV_ID, ENV_VARIANTS
from truck_env.training import zoo
from truck_env.training.schema import load_config

#: Keys the RL Zoo's ExperimentManager reads itself (the rest go to the algorithm).
ZOO_KEYS = {"env_kwargs", "n_envs", "n_timesteps", "policy", "normalize", "env_wrapper",
            "callback", "noise_type", "noise_std"}  # fmt: skip


def test_committed_files_equal_a_fresh_generation():
    files = zoo.generate()
    assert sorted(files) == ["ppo.yml", "sac.yml", "td3.yml"]
    for name, text in files.items():
        assert (zoo.HYPERPARAMS / name).read_text() == text, f"{name} is stale"
    assert zoo.main(["--check"]) == 0


def test_check_fails_on_a_stale_file(tmp_path):
    assert zoo.main(["--out", str(tmp_path)]) == 0
    assert zoo.main(["--out", str(tmp_path), "--check"]) == 0
    (tmp_path / "sac.yml").write_text("# edited by hand\n")
    assert zoo.main(["--out", str(tmp_path), "--check"]) == 1


@pytest.mark.parametrize("algo", sorted(zoo.ZOO))
def test_entries_hold_the_configs_values(algo):
    import stable_baselines3 as sb3

    data = yaml.safe_load((zoo.HYPERPARAMS / f"{algo}.yml").read_text())
    assert set(data) == set(zoo.ZOO[algo])
    assert ENV_ID in data
    cls = getattr(sb3, algo.upper())
    for env_id, entry in data.items():
        cfg = load_config(zoo.CONFIGS / f"{zoo.ZOO[algo][env_id]}.toml")
        assert entry["n_timesteps"] == cfg["total_timesteps"]
        assert entry["n_envs"] == cfg["env"]["num_envs"]
        kw = entry["env_kwargs"]
        assert kw["action_mode"] == cfg["env"]["action_mode"]
        assert kw["dynamics"] == cfg["env"]["dynamics"]
        if env_id in ENV_VARIANTS:  # the id's own defaults agree with the entry
            assert {k: kw[k] for k in ENV_VARIANTS[env_id]} == ENV_VARIANTS[env_id]
        gym.make(env_id, **kw).reset(seed=0)  # the env takes every env_kwarg
        # every other key is the algorithm's constructor argument
        assert set(entry) - ZOO_KEYS <= set(inspect.signature(cls).parameters)
        for key, v in cfg["hyperparams"].items():
            trainer_only = key in ("mirror", "odd_actor", "policy_kwargs")
            if trainer_only or (key == "n_steps" and algo != "ppo"):
                continue
            assert entry[key] == v, (env_id, key)
        if cfg["hyperparams"].get("odd_actor"):  # a class name the Zoo imports
            from rl_zoo3.utils import get_class_by_name

            from truck_env.training.symmetric import ODD_POLICIES

            assert get_class_by_name(entry["policy"]) is ODD_POLICIES[algo.upper()]
        else:
            assert entry["policy"] == "MlpPolicy"
        if "policy_kwargs" in cfg["hyperparams"]:  # a string the Zoo evaluates
            assert eval(entry["policy_kwargs"]) == cfg["hyperparams"]["policy_kwargs"]
        if cfg["hyperparams"].get("mirror"):
            ns = {"importlib": importlib}  # what the Zoo's exp_manager evaluates it with
            buf = eval(entry["replay_buffer_class"], ns)
            assert buf.__name__.startswith("Mirrored")
            assert buf is zoo.MirroredNStepReplayBuffer  # one class: pickled by reference
            n = cfg["hyperparams"]["n_steps"]
            assert eval(entry["replay_buffer_kwargs"]) == {"n_steps": n, "gamma": 0.99}
        (cb,) = entry["callback"]
        (kw_cb,) = cb.values()
        assert kw_cb["suites"] == cfg["eval"]["suites"]
        assert kw_cb["every"] == cfg["eval"]["every"]


def test_zoo_entry_refuses_what_the_zoo_cannot_hold():
    cfg = load_config(zoo.CONFIGS / "td3_setpoint_kinematic_ft.toml")
    with pytest.raises(ValueError, match="from-scratch"):
        zoo.zoo_entry(cfg, "truck_env/TruckTrailerSetpointKinematic-v0")
    cfg = load_config(zoo.CONFIGS / "ppo_steer_paper.toml")
    with pytest.raises(ValueError, match="TruckTrailerSetpoint-v0"):
        zoo.zoo_entry(cfg, "truck_env/TruckTrailerSetpoint-v0")
    cfg["hyperparams"]["reward_scale"] = 10.0
    with pytest.raises(ValueError, match="reward_scale"):
        zoo.zoo_entry(cfg, "truck_env/TruckTrailerSteer-v0")


def test_env_variants_are_registered_with_their_defaults():
    for env_id, kw in ENV_VARIANTS.items():
        env = gym.make(env_id).unwrapped
        assert env.action_mode == kw["action_mode"]
        assert gym.spec(env_id).max_episode_steps == gym.spec(ENV_ID).max_episode_steps


def _ys(env, n, seed):
    """The start y of n episodes, the first reset seeded."""
    return np.array([env.reset(seed=seed if i == 0 else None)[1]["y"] for i in range(n)])


def test_start_mix_draws_the_box_with_its_fraction():
    near = {"x": [-100, 100], "y": [40, 60], "alpha": [-90, 90], "beta": [-45, 45]}

    def mk(f):
        return zoo.StartMix(gym.make(ENV_ID, start="hard"), [{"fraction": f, "start": near}])

    ys1 = _ys(mk(1.0), 60, 0)  # fraction 1: every start in the near box
    assert ys1.min() >= 40 - 1e-9 and ys1.max() <= 60 + 1e-9
    assert _ys(mk(0.0), 60, 0).max() > 60  # fraction 0: the env's own (hard: y 40 to 200)
    # fraction 0.5: half the episodes, plus the hard box's own share of y <= 60 (1/8)
    share = np.mean(_ys(mk(0.5), 400, 0) <= 60)
    assert 0.45 < share < 0.7, share
    assert np.array_equal(_ys(mk(0.5), 30, 3), _ys(mk(0.5), 30, 3))  # the same seed
    assert not np.array_equal(_ys(mk(0.5), 30, 3), _ys(mk(0.5), 30, 4))
    # a reset that names its own start is passed through
    env = mk(1.0)
    far = {"x": [0, 1], "y": [150, 160], "alpha": [0, 1], "beta": [0, 1]}
    assert env.reset(seed=0, options={"start": far})[1]["y"] >= 150


@pytest.mark.parametrize(
    "mix, match",
    [
        ([], "non-empty"),
        ([{"fraction": 1.5, "start": "hard"}], "fraction"),
        ([{"fraction": 0.5}], "fraction and start"),
        ([{"fraction": 0.7, "start": "hard"}, {"fraction": 0.7, "start": "hard"}], "sum"),
        ([{"fraction": 0.5, "start": {"z": [0, 1]}}], "unknown"),
    ],
)
def test_start_mix_refuses_bad_input(mix, match):
    with pytest.raises(ValueError, match=match):
        zoo.StartMix(gym.make(ENV_ID), mix)


def test_odd_actor_entry_names_the_policy_class_the_zoo_imports():
    from rl_zoo3.utils import get_class_by_name

    from truck_env.training.symmetric import ODD_POLICIES

    for algo, cfg_name in (("TD3", "td3_setpoint_paper_scratch"), ("SAC", "sac_setpoint_paper"),
                           ("PPO", "ppo_setpoint_paper")):  # fmt: skip
        cfg = load_config(zoo.CONFIGS / f"{cfg_name}.toml")
        cfg["hyperparams"]["odd_actor"] = True
        entry = zoo.zoo_entry(cfg, "truck_env/TruckTrailerSetpoint-v0")
        assert get_class_by_name(entry["policy"]) is ODD_POLICIES[algo]
        assert "odd_actor" not in entry
    cfg["hyperparams"]["use_sde"] = True  # the PPO config's: its odd actor refuses gSDE
    with pytest.raises(ValueError, match="ppo_setpoint_paper: hyperparams.odd_actor: not allowed"):
        zoo.zoo_entry(cfg, "truck_env/TruckTrailerSetpoint-v0")
    # the trainer's own checks (training.symmetric.odd_policy): a bool, not with use_sde
    cfg = load_config(zoo.CONFIGS / "sac_setpoint_paper_scratch.toml")
    for bad, match in (({"odd_actor": "yes"}, "must be true or false"),
                       ({"use_sde": True}, "not allowed with use_sde")):  # fmt: skip
        c = {**cfg, "hyperparams": {**cfg["hyperparams"], **bad}}
        with pytest.raises(ValueError, match=match):
            zoo.zoo_entry(c, "truck_env/TruckTrailerSetpoint-v0")
