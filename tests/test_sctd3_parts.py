"""Parts of SCTD3 on synthetic data: twin heads, softmax psi, task inference, clustering, goal distances."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_sc import SCTD3, CostAwareSC, GoalTD3, OfflineDataset
from sb3_sc.common.buffers import OfflineReplayBuffer
from sb3_sc.common.networks import ConditionedCritic, EnsembleLinear
from sb3_sc.common.sampler import TransitionBatch, TransitionSampler
from sb3_sc.common.targets import n_step_return
from sb3_sc.common.tasks import normalize_task, sample_tasks
from sb3_sc.features import KCenters, OnlineKMeans
from sb3_sc.goal import GoalReacher

TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}


def test_ensemble_linear_equals_separate_layers():
    torch.manual_seed(0)
    ens = EnsembleLinear(2, 5, 3)
    x = torch.randn(7, 5, requires_grad=True)
    out = ens(x)
    for k in range(2):
        layer = torch.nn.Linear(5, 3)
        with torch.no_grad():
            layer.weight.copy_(ens.weight[k].T)
            layer.bias.copy_(ens.bias[k, 0])
        torch.testing.assert_close(out[k], layer(x))
    out.sum().backward()
    torch.testing.assert_close(x.grad, ens.weight.sum(0).sum(-1).expand(7, 5))


def test_critic_shape():
    critic = ConditionedCritic(obs_dim=4, cond_dim=6, action_dim=2, out_dim=6, hidden_dim=16, branch_dim=8)
    assert critic(torch.randn(3, 10), torch.randn(3, 2)).shape == (2, 3, 6)


def test_tasks_on_sphere():
    w = sample_tasks(64, torch.nn.functional.one_hot(torch.randint(10, (64,)), 10).float(), 0.5, center=True)
    torch.testing.assert_close(w.norm(dim=-1), torch.full((64,), 10**0.5))
    torch.testing.assert_close(w.mean(-1), torch.zeros(64), atol=1e-5, rtol=0)
    assert torch.all(normalize_task(torch.ones(3, 5), center=True) == 0), "a constant reward maps to 0"


def test_kmeans_finds_blobs():
    torch.manual_seed(0)
    centers = torch.tensor([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    km = OnlineKMeans(4, 2, alpha=0.1)
    for _ in range(300):
        labels = torch.randint(4, (256,))
        km.partial_fit(centers[labels] + 0.3 * torch.randn(256, 2))
    found = km.centers[torch.cdist(centers, km.centers).argmin(1)]
    torch.testing.assert_close(found, centers, atol=0.2, rtol=0)
    assert len(set(torch.cdist(centers, km.centers).argmin(1).tolist())) == 4


def test_kmeans_keeps_empty_cluster_centre():
    km = OnlineKMeans(2, 1, alpha=0.5)
    km.partial_fit(torch.tensor([[0.0], [5.0]]))
    far = km.centers[km.centers[:, 0].argmax()].clone()
    km.partial_fit(torch.tensor([[0.1], [0.2], [-0.1]]))  # nothing near the far centre
    assert far in km.centers


def test_kcenters_finds_blobs():
    torch.manual_seed(0)
    centers = torch.tensor([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    kc = KCenters(3, 2)
    points = centers[torch.randint(3, (600,))] + 0.2 * torch.randn(600, 2)
    kc.fit(points)
    assert sorted(torch.cdist(centers, kc.centers).argmin(1).tolist()) == [0, 1, 2]
    assert torch.cdist(centers, kc.centers).min(1).values.max() < 1.5


@pytest.fixture(scope="module")
def tiny_model(maze_dataset):
    env = gym.make("SC/point_mass_maze-v0")
    model = SCTD3("MlpPolicy", env, dataset=maze_dataset, n_clusters=8, latent_dim=4, batch_size=64, seed=0,
                  policy_kwargs=TINY)
    model.learn(30)
    return model


def test_infer_task_recovers_cluster_means(tiny_model, maze_dataset, rng):
    obs = maze_dataset.next_observations
    clusters = tiny_model.cluster(obs)
    true_means = rng.uniform(-1, 1, 8)
    rewards = true_means[clusters] + 0.01 * rng.standard_normal(len(obs))
    raw = tiny_model.infer_task(obs, rewards, normalize=False)
    present = np.isin(np.arange(8), clusters)
    np.testing.assert_allclose(raw[present], true_means[present], atol=0.01)
    if not present.all():  # documented: an empty cluster gets the mean of the others (0 once centred)
        np.testing.assert_allclose(raw[~present], raw[present].mean(), atol=1e-6)
    w = tiny_model.infer_task(obs, rewards)
    assert np.linalg.norm(w) == pytest.approx(8**0.5, rel=1e-5) and abs(w.mean()) < 1e-5
    centred = raw - raw.mean()
    np.testing.assert_allclose(w, centred / np.linalg.norm(centred) * 8**0.5, rtol=1e-4, atol=1e-5)


def test_reward_fit_is_the_share_of_variance_the_clusters_express(tiny_model, maze_dataset, rng):
    obs = maze_dataset.next_observations
    by_cluster = rng.uniform(-1, 1, 8)[tiny_model.cluster(obs)]
    assert tiny_model.reward_fit(obs, by_cluster) == pytest.approx(1.0, abs=1e-5)  # a reward of clusters: all
    noise = rng.standard_normal(len(obs))
    fit = tiny_model.reward_fit(obs, by_cluster + noise)
    assert fit == pytest.approx(by_cluster.var() / (by_cluster + noise).var(), abs=0.05)  # the noise: none of it
    assert tiny_model.reward_fit(obs, np.full(len(obs), 0.5)) == 1.0  # constant: nothing left to explain


def test_sf_infer_task_is_least_squares(maze_dataset, rng):
    env = gym.make("SC/point_mass_maze-v0")
    model = SCTD3("MlpPolicy", env, dataset=maze_dataset, clustering=None, latent_dim=4, batch_size=64, seed=0,
                  policy_kwargs=TINY)
    model.learn(5)
    phi = model.features(maze_dataset.next_observations)
    w_true = rng.standard_normal(4)
    raw = model.infer_task(maze_dataset.next_observations, phi @ w_true, normalize=False)
    np.testing.assert_allclose(raw, w_true, rtol=1e-3, atol=1e-3)


def test_sf_infer_task_is_the_same_at_every_call_on_ill_conditioned_features(maze_dataset, rng):
    model = SCTD3("MlpPolicy", "SC/point_mass_maze-v0", dataset=maze_dataset, clustering=None, latent_dim=4,
                  batch_size=64, seed=0, policy_kwargs=TINY)
    last = model.policy.encoder.net[-1]
    with torch.no_grad():  # two latent coordinates nearly equal: condition number ~1e5, as trained latents have
        last.weight[3] = last.weight[2] * (1 + 1e-5)
        last.bias[3] = last.bias[2] * (1 + 1e-5)
    obs = maze_dataset.next_observations
    rewards = rng.standard_normal(len(obs))
    tasks = [model.infer_task(obs, rewards, normalize=False) for _ in range(5)]
    for task in tasks[1:]:
        np.testing.assert_array_equal(task, tasks[0])
    expected = np.linalg.lstsq(model.features(obs).astype(np.float64), rewards, rcond=None)[0]
    np.testing.assert_allclose(tasks[0], expected, rtol=1e-4, atol=1e-3)


def test_sampler_draws_real_triples(maze_dataset):
    sampler = TransitionSampler(OfflineReplayBuffer(maze_dataset), seed=0)
    batch = sampler.sample(256)
    triples = {np.concatenate([s, a, s2]).tobytes() for s, a, s2 in
               zip(maze_dataset.observations, maze_dataset.actions, maze_dataset.next_observations)}
    for s, a, s2 in zip(batch.observations.numpy(), batch.actions.numpy(), batch.next_observations.numpy()):
        assert np.concatenate([s, a, s2]).tobytes() in triples
    # future states lie in the same episode, at or after s'
    index = {o.tobytes(): i for i, o in enumerate(maze_dataset.next_observations)}
    ep = maze_dataset.episode_ids
    for s2, f in zip(batch.next_observations.numpy(), batch.future_observations.numpy()):
        i, j = index[s2.tobytes()], index[f.tobytes()]
        assert ep[i] == ep[j] and j >= i


def test_sampler_n_step_later_states(maze_dataset):
    sampler = TransitionSampler(OfflineReplayBuffer(maze_dataset), seed=0, n_step=4)
    index = {o.tobytes(): i for i, o in enumerate(maze_dataset.next_observations)}
    last = maze_dataset.episode_starts + maze_dataset.episode_lengths - 1
    for _ in range(20):  # enough batches to meet episode ends
        batch = sampler.sample(256)
        later, valid = batch.later_observations.numpy(), batch.later_valid.numpy()
        np.testing.assert_array_equal(later[0], batch.next_observations.numpy())
        for b in range(256):
            t = index[later[0, b].tobytes()]
            end = last[maze_dataset.episode_ids[t]]
            for j in range(4):
                assert valid[j, b] == (t + j <= end)
                np.testing.assert_array_equal(later[j, b], maze_dataset.next_observations[min(t + j, end)])
    assert not batch.later_valid.all(), "some batch should reach an episode's end"


def test_n_step_td_target():
    """Stops at the goal (exact return), at a terminal (no bootstrap), at the episode's end or after n."""
    gamma = 0.9
    reacher = GoalReacher(1, 1, hidden_dim=8, branch_dim=4, gamma=gamma, target_policy_noise=0.0,
                          target_noise_clip=0.0,
                          n_step=4)
    later = torch.tensor([[1.0, 1, 1, 1], [2, 2, 2, 2], [3, 3, 3, 3], [4, 4, 4, 4]]).unsqueeze(-1)  # (n=4, B=4, 1)
    discounts = torch.ones(4, 4)
    discounts[1, 2] = 0.0  # sample 2: s_{t+2} is terminal
    valid = torch.ones(4, 4, dtype=torch.bool)
    valid[2:, 3] = False  # sample 3: the episode ends at s_{t+2}
    goals = torch.tensor([[3.0], [9.0], [9.0], [9.0]])  # sample 0 reaches its goal at s_{t+3}
    obs = torch.zeros(4, 1)
    batch = TransitionBatch(obs, obs, later[0], discounts[0], later[0], later, discounts, valid)
    target = reacher.td_target(batch, goals)

    def bootstrap(state: torch.Tensor, goal: torch.Tensor) -> float:
        with torch.no_grad():
            action = reacher.actor(torch.cat([state, goal]).reshape(1, 2))
            return float(reacher.q_values(reacher.critic_target, state.reshape(1, 1), goal.reshape(1, 1),
                                          action).min(0).values)

    def ret(m: int) -> float:
        return -(1 - gamma**m) / (1 - gamma)

    expected = [ret(3), ret(4) + gamma**4 * bootstrap(later[3, 1], goals[1]), ret(2),
                ret(2) + gamma**2 * bootstrap(later[1, 3], goals[3])]
    np.testing.assert_allclose(target.numpy(), expected, rtol=1e-5)
    reacher.n_step = 1  # the batch still carries 4 later states: only s' may be used
    one_step = reacher.td_target(batch, goals)  # -1 + gamma Q'(s')
    np.testing.assert_allclose(one_step.numpy(), [-1 + gamma * bootstrap(later[0, b], goals[b]) for b in range(4)],
                               rtol=1e-5)


def test_n_step_successor_features():
    """Discounted features up to n steps, none past a terminal, stopping at the episode's end."""
    gamma = 0.9
    phi = torch.arange(18, dtype=torch.float32).reshape(3, 3, 2)  # (m=3, B=3, d=2)
    later = torch.arange(9, dtype=torch.float32).reshape(3, 3, 1)
    discounts = torch.ones(3, 3)
    discounts[1, 1] = 0.0  # sample 1: s_{t+2} is terminal
    valid = torch.ones(3, 3, dtype=torch.bool)
    valid[1:, 2] = False  # sample 2: the episode ends at s'
    summed, boot_obs, boot = n_step_return(phi, later, discounts, valid, gamma)
    expected = torch.stack([phi[0, 0] + gamma * phi[1, 0] + gamma**2 * phi[2, 0],
                            phi[0, 1] + gamma * phi[1, 1], phi[0, 2]])
    torch.testing.assert_close(summed, expected)
    torch.testing.assert_close(boot, torch.tensor([gamma**3, 0.0, gamma]))
    torch.testing.assert_close(boot_obs[[0, 2]], torch.stack([later[2, 0], later[0, 2]]))
    one = n_step_return(phi[:1], later[:1], discounts[:1], valid[:1], gamma)  # Eq. (7): phi(s'), s', gamma d
    torch.testing.assert_close(one[0], phi[0])
    torch.testing.assert_close(one[2], gamma * discounts[0])


def test_window_needs_the_later_states():
    obs = torch.zeros(2, 1)
    batch = TransitionBatch(obs, obs, obs, torch.ones(2), obs)
    assert batch.window(1)[0].shape == (1, 2, 1)
    with pytest.raises(ValueError, match="3-step target needs a batch with later states"):
        batch.window(3)


def test_n_step_needs_a_dataset():
    with pytest.raises(ValueError, match="need a dataset"):
        GoalTD3("MlpPolicy", "SC/point_mass_maze-v0", n_step=5)


def corridor_dataset(n_episodes: int = 40, length: int = 60) -> OfflineDataset:
    """A 1-D corridor: s in {0..19}, actions move left/right by one cell."""
    rng = np.random.default_rng(0)
    obs_rows, act_rows, lengths = [], [], []
    for _ in range(n_episodes):
        s = rng.integers(20)
        rows, acts = [[s]], [[0.0]]
        for _ in range(length):
            a = rng.choice([-1.0, 1.0])
            s = int(np.clip(s + a, 0, 19))
            rows.append([s])
            acts.append([a])
        obs_rows.append(np.array(rows, np.float32) / 10.0)
        act_rows.append(np.array(acts, np.float32))
        lengths.append(length)
    obs = np.concatenate(obs_rows)
    return OfflineDataset(obs, np.concatenate(act_rows), np.ones(len(obs)), obs.astype(np.float64),
                          np.array(lengths))


class Corridor(gym.Env):
    """The corridor's spaces (offline learning only resets the env)."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}


def test_goal_reacher_distances_grow_with_true_distance():
    data = corridor_dataset()
    model = GoalTD3("MlpPolicy", Corridor(), dataset=data, batch_size=128, learning_rate=1e-3, gamma=0.9,
                    goal_mix=(0.3, 0.4, 0.3), seed=0, policy_kwargs={"hidden_dim": 64, "branch_dim": 32})
    model.learn(1500)
    start = np.full((10, 1), 0.5, np.float32)
    goals = np.array([[0.5 + 0.1 * k] for k in range(10)], np.float32)
    d = model.distance(start, goals)
    rho = np.corrcoef(np.argsort(np.argsort(d)), np.arange(10))[0, 1]
    assert rho > 0.9, f"distance estimates {d} should grow with the true distance"
    assert d[0] < d[-1]


def test_kmeans_reseeds_long_empty_clusters():
    km = OnlineKMeans(2, 1, alpha=0.5, reseed_after=3)
    km.partial_fit(torch.tensor([[0.0], [100.0]]))
    for _ in range(3):  # the cluster at 100 stays empty
        km.partial_fit(torch.tensor([[0.1], [0.2], [-0.1]]))
    assert km.centers.max() < 1, "the dead centre moved to a batch point"


def test_task_from_occupancy_matches_visits(tiny_model, maze_dataset):
    s0 = maze_dataset.observations[0]
    w0 = normalize_task(torch.randn(8, generator=torch.Generator().manual_seed(3)), center=True).numpy()
    desired = tiny_model.successor_clusters(s0, task=w0)[0]
    start = -w0  # the opposite task: far from the desired visits
    tiny_model.set_task(start)
    w = tiny_model.task_from_occupancy(s0, desired, steps=150)
    assert np.linalg.norm(w) == pytest.approx(8**0.5, rel=1e-5)
    err = lambda task: np.abs(tiny_model.successor_clusters(s0, task=task)[0] - desired).sum()  # noqa: E731
    assert err(w) < 0.5 * err(start)
    tiny_model._task = None


def test_successor_clusters_of_given_actions(tiny_model, maze_dataset):
    """psi(s, a; w) of the policy's own actions is psi(s, pi(s; w); w); other actions are valued as given, with
    one task per row as row by row, and one observation alone; a wrong number of actions is refused."""
    obs = maze_dataset.observations[:6]
    tasks = normalize_task(torch.randn(6, 8, generator=torch.Generator().manual_seed(1)), center=True).numpy()
    w = tasks[0]
    own = tiny_model.predict(obs, deterministic=True, task=w)[0]
    np.testing.assert_allclose(tiny_model.successor_clusters(obs, task=w, actions=own),
                               tiny_model.successor_clusters(obs, task=w), rtol=1e-5)
    other = tiny_model.successor_clusters(obs, task=w, actions=-own)
    assert other.shape == (6, 8) and not np.allclose(other @ w, tiny_model.successor_clusters(obs, task=w) @ w)
    per_row = tiny_model.successor_clusters(obs, task=tasks, actions=-own)
    for i in range(6):
        np.testing.assert_allclose(per_row[i], tiny_model.successor_clusters(obs[i], task=tasks[i], actions=-own[i])[0],
                                   rtol=1e-5)
    with pytest.raises(ValueError, match=r"task has shape \(3, 8\): expected one task, or one per observation \(6\)"):
        tiny_model.successor_clusters(obs, task=tasks[:3])
    for wrong in (np.zeros((6, 3)), np.zeros((3, 2)), np.zeros((12, 1))):
        with pytest.raises(ValueError, match=r"actions have shape .*: expected one action of dim 2 per observation"):
            tiny_model.successor_clusters(obs, task=w, actions=wrong)


def test_cost_aware_fit_recovers_the_control_cost(tiny_model, maze_dataset):
    """On rewards phi(s') . w + c ||a||^2, set_reward finds c, and w is Eq. (10) on what the cost leaves."""
    next_obs, actions = maze_dataset.next_observations[:2000], maze_dataset.actions[:2000]
    w_true = np.random.default_rng(0).normal(size=8)
    rewards = tiny_model.features(next_obs) @ w_true - 0.7 * (actions ** 2).sum(1)
    agent = CostAwareSC(tiny_model, seed=0)
    task = agent.set_reward(next_obs, rewards, actions)
    assert agent.cost == pytest.approx(-0.7, abs=1e-6)
    np.testing.assert_allclose(task, tiny_model.infer_task(next_obs, rewards + 0.7 * (actions ** 2).sum(1)),
                               atol=1e-5)
    seen = tiny_model.features(next_obs).sum(0) > 0
    np.testing.assert_allclose(agent.w[seen], w_true[seen], atol=1e-5)


def test_cost_aware_acting(tiny_model, maze_dataset):
    """A cost that outweighs every value stops the agent; without one it takes a candidate worth at least
    pi(s; w); SB3's evaluate_policy runs it on the plain env; bad input is refused."""
    next_obs, actions = maze_dataset.next_observations[:500], maze_dataset.actions[:500]
    obs = maze_dataset.observations[:4]
    agent = CostAwareSC(tiny_model, n_uniform=8, seed=0)
    with pytest.raises(ValueError, match="no task: call set_reward"):
        agent.predict(obs)
    agent.set_reward(next_obs, -1e4 * (actions ** 2).sum(1), actions)
    np.testing.assert_array_equal(agent.predict(obs)[0], np.zeros((4, 2), np.float32))
    assert agent.predict(obs[0])[0].shape == (2,)
    agent.set_reward(next_obs, tiny_model.features(next_obs) @ np.arange(8.0), actions)
    assert abs(agent.cost) < 1e-6
    chosen, own = agent.predict(obs)[0], tiny_model.predict(obs, deterministic=True, task=agent.task)[0]
    for s, a, a_pi in zip(obs, chosen, own, strict=True):
        assert agent.values(s, a[None])[0] >= agent.values(s, a_pi[None])[0] - 1e-4  # float32 batches
    env = Monitor(gym.make("SC/point_mass_maze-v0", max_episode_steps=5))
    mean, _ = evaluate_policy(agent, env, n_eval_episodes=1)
    assert np.isfinite(mean)
    with pytest.raises(ValueError, match=r"actions have shape \(500, 3\): expected one action of dim 2 per reward"):
        agent.set_reward(next_obs, np.zeros(500), np.zeros((500, 3)))
    with pytest.raises(ValueError, match=r"actions have shape \(499, 2\): expected one action of dim 2 per reward"):
        agent.set_reward(next_obs, np.zeros(500), actions[:499])
    with pytest.raises(ValueError, match="499 next observations but 500 rewards"):
        agent.set_reward(next_obs[:499], np.zeros(500), actions)
    with pytest.raises(ValueError, match="n_uniform must be >= 0"):
        CostAwareSC(tiny_model, n_uniform=-1)
