"""FBTD3: the FB and orthonormality losses against hand computations, the min over twins, task
inference, and learn/predict/save/load."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.logger import configure

from sb3_sc import FBTD3
from sb3_sc.fb import fb_loss, orthonormality_loss
from sb3_sc.zoo import RUN_KEYS, load_preset

TINY = {"hidden_dim": 32, "branch_dim": 16, "backward_hidden_dim": 32}
MAZE = "SC/point_mass_maze-v0"
D = 6


def tiny(data, **kwargs):
    kwargs.setdefault("z_dim", D)
    return FBTD3("MlpPolicy", gym.make(MAZE), dataset=data, batch_size=32, seed=0, policy_kwargs=TINY, **kwargs)


@pytest.fixture(scope="module")
def trained(maze_dataset):
    """A tiny model trained a little, so that online and target networks differ; no target-policy noise,
    so that the targets are deterministic."""
    model = tiny(maze_dataset, target_policy_noise=0.0)
    model.learn(30)
    return model


def test_orthonormality_loss_hand_computation_and_zero_when_orthonormal():
    rng = np.random.default_rng(0)
    b = rng.normal(size=(5, 3))
    n, d = b.shape
    pairs = [(b[i] @ b[j]) ** 2 for i in range(n) for j in range(n) if i != j]
    expected = np.mean(pairs) - 2 * np.mean([b[i] @ b[i] for i in range(n)]) + d
    assert float(orthonormality_loss(torch.tensor(b))) == pytest.approx(expected, rel=1e-10)
    # B = sqrt(d) u with u uniform on the sphere has E[B B^T] = I: the term is 0 in expectation
    u = torch.nn.functional.normalize(torch.randn(200, 256, 4, generator=torch.Generator().manual_seed(0)), dim=-1)
    values = torch.stack([orthonormality_loss(2.0 * batch) for batch in u])
    assert abs(float(values.mean())) < 0.05 and float(values.std()) < 0.5
    collapsed = torch.full((256, 4), 1.0)  # rank one: ||E[B B^T] - I||^2 = ||11^T - I||^2 = d^2 - d
    assert float(orthonormality_loss(collapsed)) == pytest.approx(12.0)


def hand_fb_loss(forward, backward, target_f, target_b, discounts):
    """The FB loss with loops over twins and pairs."""
    n_twins, n, _ = forward.shape
    target = [[min(target_f[k, i] @ target_b[j] for k in range(n_twins)) for j in range(n)] for i in range(n)]
    off_diagonal = diagonal = 0.0
    for k in range(n_twins):
        residuals = [(forward[k, i] @ backward[j] - discounts[i] * target[i][j]) ** 2
                     for i in range(n) for j in range(n) if i != j]
        off_diagonal += 0.5 * np.mean(residuals)
        diagonal -= np.mean([forward[k, i] @ backward[i] for i in range(n)])
    return off_diagonal, diagonal


def test_fb_losses_match_hand_computation(trained):
    model, policy = trained, trained.policy
    batch = model.sampler.sample(12)
    batch = batch._replace(discounts=torch.ones(12).index_fill(0, torch.tensor([3]), 0.0))  # one terminal row
    z = model.sample_z(batch.observations)
    logs = {k: v.detach() for k, v in model.fb_losses(batch, z).items()}
    with torch.no_grad():
        next_oz = torch.cat([batch.next_observations, z], -1)
        next_actions = model.actor(next_oz).clamp(-1 + 1e-6, 1 - 1e-6)  # target_policy_noise 0: a' = pi(s', z)
        nets = (model.critic(torch.cat([batch.observations, z], -1), batch.actions),
                policy.backward_net(batch.next_observations),
                policy.critic_target(next_oz, next_actions), policy.backward_target(batch.next_observations))
    forward, backward, target_f, target_b = (x.double().numpy() for x in nets)
    assert not np.allclose(forward, model.critic_target(torch.cat([batch.observations, z], -1),
                                                        batch.actions).detach().numpy()), "targets have moved"
    off_diagonal, diagonal = hand_fb_loss(forward, backward, target_f, target_b, model.gamma * batch.discounts.numpy())
    assert float(logs["fb_offdiag"]) == pytest.approx(off_diagonal, rel=1e-5)
    assert float(logs["fb_diag"]) == pytest.approx(diagonal, rel=1e-5)
    assert float(logs["ortho_loss"]) == pytest.approx(float(orthonormality_loss(torch.tensor(backward))), rel=1e-5)
    m = forward @ backward.T  # (twins, n, n): the mass diagnostic is the mean of its off-diagonal entries
    assert float(logs["fb_mass"]) == pytest.approx((m.sum((1, 2)) - np.trace(m, axis1=1, axis2=2)).mean() / (12 * 11),
                                                   rel=1e-5)
    # the pure function, on tensors where every choice (twin, row, column) matters
    g = torch.Generator().manual_seed(1)
    f, tf = torch.randn(2, 2, 7, 3, generator=g)
    b, tb = torch.randn(2, 7, 3, generator=g)
    disc = torch.linspace(0.0, 0.99, 7)
    got = fb_loss(f, b, (tf @ tb.T).min(0).values, disc)
    want = hand_fb_loss(f.double().numpy(), b.double().numpy(), tf.double().numpy(), tb.double().numpy(), disc.numpy())
    np.testing.assert_allclose([float(x) for x in got], want, rtol=1e-5)


def test_actor_loss_is_min_over_twins(maze_dataset):
    model = tiny(maze_dataset, target_policy_noise=0.0)
    model.learn(10)
    batch = model.sampler.sample(16)
    obs = batch.observations
    z = model.sample_z(obs)
    oz = torch.cat([obs, z], -1)
    with torch.no_grad():
        q = (model.critic(oz, model.actor(oz).clamp(-1 + 1e-6, 1 - 1e-6)) * z).sum(-1)
    assert not torch.allclose(q[0], q[1]), "twins differ"
    for i in range(3):  # q_values: the same smaller twin, one task per call
        assert model.q_values(obs[i:i + 1].numpy(), task=z[i].numpy())[0] == pytest.approx(float(q[:, i].min()),
                                                                                            rel=1e-4, abs=1e-6)
        # successor_mass: the same F, contracted with E_rho[B] (rho: the batch's next states) instead of z
        with torch.no_grad():
            mean_b = model.policy.backward_net(batch.next_observations).mean(0)
            mass = (model.critic(oz[i:i + 1], model.actor(oz[i:i + 1])) @ mean_b).min(0).values
        got = model.successor_mass(obs[i:i + 1].numpy(), batch.next_observations.numpy(), task=z[i].numpy())
        assert got.shape == (1,) and got[0] == pytest.approx(float(mass[0]), rel=1e-4, abs=1e-6)
    # a whole gradient step on this batch and these z, F and B held fixed (learning rate 0): its actor loss
    for optimizer in (model.critic.optimizer, model.policy.backward_net.optimizer):
        optimizer.param_groups[0]["lr"] = 0.0
    actor_before = [p.clone() for p in model.actor.parameters()]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(model, "sample_z", lambda observations: z)
        logs = model._gradient_step(batch)
    assert float(logs["actor_loss"]) == pytest.approx(float(-q.min(0).values.mean()), rel=1e-5)
    assert float(logs["q"]) == pytest.approx(float(q.mean()), rel=1e-5, abs=1e-6)
    assert not all(torch.equal(a, b) for a, b in zip(actor_before, model.actor.parameters()))


def test_sample_z_on_the_sphere_with_states_mixed_in(maze_dataset):
    obs = tiny(maze_dataset).sampler.sample(64).observations
    backward = {}
    for ratio in (0.0, 1.0):
        model = tiny(maze_dataset, mix_ratio=ratio)
        z = model.sample_z(obs)
        torch.testing.assert_close(z.norm(dim=-1), torch.full((64,), D**0.5))
        backward[ratio] = model.policy.backward_net(obs).detach()
        from_states = (z[:, None] - backward[ratio][None]).abs().amax(-1).min(-1).values < 1e-5
        assert bool(from_states.all()) == (ratio == 1.0) and not (ratio == 0.0 and bool(from_states.any()))
    model = tiny(maze_dataset)
    from_states = (model.sample_z(obs)[:, None] - backward[1.0][None]).abs().amax(-1).min(-1).values < 1e-5
    assert 0.3 < float(from_states.float().mean()) < 0.7


def test_infer_task_of_a_reward_linear_in_backward(trained, maze_dataset):
    next_obs = maze_dataset.next_observations[:2000]
    backward = trained.backward(next_obs).astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(backward, axis=-1), D**0.5, rtol=1e-5)
    z0 = np.random.default_rng(0).normal(size=D)
    rewards = backward @ z0
    # z = E[r B] = Cov(B) z0: parallel to z0 only up to B's covariance (Cov is far from I in a tiny model)
    cov = backward.T @ backward / len(backward)
    np.testing.assert_allclose(trained.infer_task(next_obs, rewards, normalize=False), cov @ z0, rtol=1e-4,
                               atol=1e-5)
    z = trained.infer_task(next_obs, rewards)
    np.testing.assert_allclose(z, D**0.5 * cov @ z0 / np.linalg.norm(cov @ z0), rtol=1e-4, atol=1e-5)
    whitened = np.linalg.solve(cov, z)
    assert whitened @ z0 / np.linalg.norm(whitened) / np.linalg.norm(z0) == pytest.approx(1.0, abs=1e-4)
    assert z @ z0 > 0
    np.testing.assert_allclose(trained.infer_task(next_obs, 5 * rewards), z, rtol=1e-5)  # the scale is irrelevant
    with pytest.raises(ValueError, match="observations but"):
        trained.infer_task(next_obs, rewards[:-1])


def test_learn_predict_save_load_round_trip(maze_dataset, tmp_path):
    maze_dataset.save(tmp_path / "data")
    model = tiny(maze_dataset)
    model.set_logger(configure(str(tmp_path / "log"), ["csv"]))
    checkpoint = CheckpointCallback(save_freq=10, save_path=str(tmp_path / "ckpt"), name_prefix="fb")
    model.learn(20, callback=checkpoint, progress_bar=True)
    assert model.num_timesteps == 20 and sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == [
        "fb_10_steps.zip", "fb_20_steps.zip"]
    assert "train/fb_loss" in (tmp_path / "log" / "progress.csv").read_text()
    z = model.infer_task(maze_dataset.next_observations, maze_dataset.next_observations[:, 0])
    assert model.task is None
    with pytest.raises(ValueError, match="no task"):
        model.predict(maze_dataset.observations[:3])
    model.set_task(z)
    np.testing.assert_array_equal(model.task, z)
    obs = maze_dataset.observations[:50]
    action = model.predict(obs, deterministic=True)[0]
    assert action.shape == (50, 2)
    np.testing.assert_array_equal(model.predict(np.concatenate([obs, np.tile(z, (50, 1))], -1),
                                                deterministic=True)[0], action)
    model.save(tmp_path / "model")
    loaded = FBTD3.load(tmp_path / "model", env=gym.make(MAZE))
    assert loaded.dataset is not None and len(loaded.dataset) == len(maze_dataset), "dataset reloaded by path"
    np.testing.assert_array_equal(loaded.task, z)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], action)
    np.testing.assert_array_equal(loaded.backward(obs), model.backward(obs))
    np.testing.assert_array_equal(loaded.q_values(obs), model.q_values(obs))
    for name in ("actor", "critic", "policy.backward_net"):
        a = loaded.get_parameters()[f"{name}.optimizer"]["state"]
        b = model.get_parameters()[f"{name}.optimizer"]["state"]
        assert a and a.keys() == b.keys() and all(torch.equal(a[k]["exp_avg"], b[k]["exp_avg"]) for k in a)
    torch.testing.assert_close(loaded.policy.backward_target.state_dict(), model.policy.backward_target.state_dict())
    loaded.learn(10, reset_num_timesteps=False)
    assert loaded.num_timesteps == 30


def test_online_reward_free_learning():
    model = FBTD3("MlpPolicy", gym.make(MAZE), z_dim=D, batch_size=32, seed=0, policy_kwargs=TINY,
                  online_kwargs={"learning_starts": 50})
    model.learn(120)
    assert model.replay_buffer.size() == 120 and model._n_updates > 0
    assert np.linalg.norm(model._exploration) == pytest.approx(D**0.5, rel=1e-5)


@pytest.mark.parametrize("env_id", ["SC/point_mass_maze-v0", "SC/walker-v0", "SC/cheetah-v0", "SC/quadruped-v0"])
def test_presets(env_id):
    paper, cpu = load_preset(env_id, "paper", algo="fbtd3"), load_preset(env_id, "cpu", algo="fbtd3")
    assert paper["batch_size"] == 1024 and paper["learning_rate"] == 1e-4 and paper["tau"] == 0.01
    assert paper["mix_ratio"] == 0.5 and paper["ortho_coef"] == 1.0 and paper["n_timesteps"] == 1_000_000
    assert paper["z_dim"] == (100 if "maze" in env_id else 50)
    assert paper["gamma"] == (0.99 if "maze" in env_id else 0.98)
    assert paper["policy_kwargs"] == {"hidden_dim": 1024, "branch_dim": 512, "backward_hidden_dim": 512,
                                      "backward_lr_coef": 1.0}
    args = {k: v for k, v in cpu.items() if k not in RUN_KEYS}
    model = FBTD3("MlpPolicy", gym.make(env_id), **args)  # every preset key is an FBTD3 argument
    assert model.policy.hidden_dim <= 256
