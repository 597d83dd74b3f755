"""hyperparams.odd_actor: TD3's, SAC's and PPO's actors odd in the mirror (x, alpha, beta) by
construction; saved models load with SB3 alone, export to ONNX, and export-safe refuses them."""

import numpy as np
import pytest

from truck_env.training.sb3_train import train
from truck_env.training.schema import load_config

CONFIG = """
algo = "{algo}"
seed = 2
total_timesteps = 400
[env]
num_envs = 4
action_mode = "setpoint"
[hyperparams]
learning_starts = 100
buffer_size = 2000
batch_size = 32
mirror = true
odd_actor = {odd}
{extra}
policy_kwargs = {{ net_arch = [16, 16] }}
"""

M = np.array([-1, 1, -1, -1], np.float32)


PPO_CONFIG = (
    CONFIG.replace("learning_starts = 100\nbuffer_size = 2000\n", "")
    .replace("mirror = true\n", "")
    .replace("batch_size = 32", "batch_size = 32\nn_steps = 64")
)


def _train(tmp_path, algo, odd="true", extra=""):
    p = tmp_path / f"{algo}.toml"
    text = PPO_CONFIG if algo in ("PPO", "A2C") else CONFIG
    p.write_text(text.format(algo=algo, odd=odd, extra=extra))
    return train(load_config(p), out=tmp_path / algo)


@pytest.mark.parametrize("algo", ["TD3", "SAC", "PPO"])
def test_odd_actor_is_odd_and_loads_with_sb3_alone(tmp_path, algo):
    import stable_baselines3 as sb3
    import torch

    from truck_env.training.hyperparams import MIRROR, mirror_obs
    from truck_env.training.symmetric import ODD_POLICIES

    _train(tmp_path, algo)
    model = getattr(sb3, algo).load(tmp_path / algo / "model.zip", device="cpu")
    assert type(model.policy) is ODD_POLICIES[algo]
    obs = torch.as_tensor(np.random.default_rng(1).uniform(-2, 2, (256, 4)).astype(np.float32))
    mirrored = obs * torch.as_tensor(M)
    assert tuple(M) == MIRROR and torch.equal(mirror_obs(obs), mirrored)
    with torch.no_grad():
        if algo == "TD3":
            a, b = model.policy.actor(obs), model.policy.actor(mirrored)
            assert torch.equal(b, -a)  # exactly: (f(Ms) - f(s)) / 2 = -(f(s) - f(Ms)) / 2
            assert torch.equal(model.policy.actor_target(mirrored), -model.policy.actor_target(obs))
        elif algo == "SAC":
            (ma, la, _), (mb, lb, _) = (model.policy.actor.get_action_dist_params(o)
                                        for o in (obs, mirrored))  # fmt: skip
            assert torch.equal(mb, -ma) and torch.equal(lb, la)
        else:  # the Gaussian's mean odd, its (state-independent) std the same
            # (SB3 reuses one distribution object: read each before the next call)
            d = model.policy.get_distribution(mirrored).distribution
            mb, sb = d.mean.clone(), d.stddev.clone()
            d = model.policy.get_distribution(obs).distribution
            assert torch.equal(mb, -d.mean) and torch.equal(sb, d.stddev)
            # the rollout's and the update's log-probabilities are that distribution's
            want = d.log_prob(torch.zeros_like(d.mean)).sum(dim=1)
            acts, _, logp = model.policy(obs)
            _, logp2, _ = model.policy.evaluate_actions(obs, acts)
            torch.testing.assert_close(logp2, logp)
            _, logp0, _ = model.policy.evaluate_actions(obs, torch.zeros_like(acts))
            torch.testing.assert_close(logp0, want)
        centre = torch.zeros((3, 4))
        centre[:, 1] = torch.tensor([-1.0, 0.0, 1.5])  # only y off the centre line
        assert torch.all(model.policy._predict(centre, deterministic=True) == 0)
    # predict unscales the action in float32: odd to rounding
    pa = model.predict(obs.numpy(), deterministic=True)[0]
    pb = model.predict(mirrored.numpy(), deterministic=True)[0]
    np.testing.assert_allclose(pb, -pa, atol=1e-6)
    assert np.any(np.abs(pa) > 1e-3)  # not odd by being zero


@pytest.mark.parametrize("algo", ["TD3", "SAC", "PPO"])
def test_odd_actor_exports_to_onnx_not_to_the_safe_archive(tmp_path, algo):
    pytest.importorskip("onnx")
    from truck_env.benchmark.safe_load import export_safe
    from truck_env.onnx import OnnxPolicy
    from truck_env.training.onnx_export import export_onnx

    _train(tmp_path, algo)
    src = tmp_path / algo / "model.zip"
    out = tmp_path / f"{algo}.onnx"
    export_onnx(src, out, mode="setpoint")
    from truck_env.benchmark.resolve import load_sb3_model

    model, _ = load_sb3_model(str(src), algo)
    obs = np.random.default_rng(3).uniform(-2, 2, (128, 4)).astype(np.float32)
    got = OnnxPolicy(out).predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(got, model.predict(obs, deterministic=True)[0], atol=1e-5)
    with pytest.raises(ValueError, match="custom policy class"):
        export_safe(src, tmp_path / "safe.zip", mode="setpoint", algo=algo)
    assert not (tmp_path / "safe.zip").exists()


@pytest.mark.parametrize(
    ("algo", "odd", "extra", "match"),
    [
        ("SAC", "true", "use_sde = true", "odd_actor: not allowed with use_sde"),
        ("TD3", '"yes"', "", "odd_actor must be true or false"),
    ],
)
def test_bad_odd_actor(tmp_path, algo, odd, extra, match):
    p = tmp_path / "bad.toml"
    p.write_text(CONFIG.format(algo=algo, odd=odd, extra=extra))
    cfg = load_config(p)
    with pytest.raises(ValueError, match=match):
        train(cfg, out=tmp_path / "run")
    assert not (tmp_path / "run" / "model.zip").exists()


def test_odd_policy_names_the_algorithms_it_has():
    from truck_env.training.symmetric import ODD_POLICIES, OddActorCriticPolicy, odd_policy

    assert odd_policy("PPO", {"odd_actor": True}) is OddActorCriticPolicy
    assert ODD_POLICIES["A2C"] is OddActorCriticPolicy
    hp = {"odd_actor": False, "gamma": 0.9}
    assert odd_policy("TD3", hp) is None and hp == {"gamma": 0.9}  # popped
    with pytest.raises(ValueError, match="odd_actor: allowed for TD3, SAC, PPO, A2C, not DDPG"):
        odd_policy("DDPG", {"odd_actor": True})
    with pytest.raises(ValueError, match="odd_actor: not allowed with use_sde"):
        odd_policy("PPO", {"odd_actor": True, "use_sde": True})
