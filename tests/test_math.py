"""Tests that pin the math: the USFA and goal-reacher TD targets and actor losses (Eq. 7, the lower twin),
Observation 1 (psi is the successor representation, summed per cluster), Eq. (10) and Eq. (11).

All on a small deterministic ring whose dynamics ignore the action: s -> s + 1 mod S, one-hot
observations. Every policy then has the same transition matrix P, so psi has one right answer.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from torch import nn

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.networks import optimize, policy_q
from sb3_sc.common.sampler import TransitionBatch
from sb3_sc.common.tasks import normalize_task
from sb3_sc.goal import GoalReacher

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "studies"))
from levers import LeverSCTD3, LeverUSFA

S = 5  # ring states
GAMMA = 0.8
TINY = {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 16}
STATES = torch.eye(S)


class Ring(gym.Env):
    """The ring's spaces: one-hot states, a 1-D action the dynamics ignore (offline learning only resets)."""

    observation_space = gym.spaces.Box(0, 1, (S,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        return STATES[0].numpy(), {}


def ring_dataset(repeats: int = 20) -> OfflineDataset:
    """Episodes of S steps from every state, uniform random actions."""
    rng = np.random.default_rng(0)
    episodes = [(start + np.arange(S + 1)) % S for start in range(S)] * repeats
    obs = STATES.numpy()[np.concatenate(episodes)]
    actions = rng.uniform(-1, 1, (len(obs), 1)).astype(np.float32)
    actions[:: S + 1] = 0.0  # each episode's reset row
    return OfflineDataset(obs, actions, np.ones(len(obs)), obs.astype(np.float64), np.full(len(episodes), S))


def ring_model(centres: list[int], **kwargs: Any) -> SCTD3:
    """An SC model on the ring whose cluster centres are the latents of ``centres``: each of those
    states is its own cluster's centre, the others join the nearest. Only the USFA trains
    (``feature_steps=0`` freezes the encoder and the clusters)."""
    model = LeverSCTD3("MlpPolicy", Ring(), dataset=ring_dataset(), features="laplacian", n_clusters=len(centres),
                       latent_dim=4, gamma=GAMMA, feature_steps=0, batch_size=64, seed=0, policy_kwargs=TINY, **kwargs)
    clusterer = model.policy.clusterer
    assert clusterer is not None
    with torch.no_grad():
        clusterer.centers.copy_(model.policy.encoder(STATES[centres]))
        clusterer.fitted.fill_(True)
    return model


def successor_representation() -> np.ndarray:
    """The ring's SR of Observation 1, which counts visits from S_{t+1}: sum_k gamma^k P^{k+1} = P (I - gamma P)^-1."""
    P = np.roll(np.eye(S), 1, axis=1)  # s -> s + 1 mod S
    return P @ np.linalg.inv(np.eye(S) - GAMMA * P)


class TableCritic(nn.Module):
    """Twin heads (2, B, out) with known outputs: a table row per one-hot state (the input's first S
    columns) plus a per-twin slope times the action. Its optimizer has learning rate 0: it stays fixed."""

    def __init__(self, table: torch.Tensor, slope: torch.Tensor) -> None:
        super().__init__()
        self.table, self.slope = nn.Parameter(table), nn.Parameter(slope)  # (2, S, out), (2, 1, out)
        self.optimizer = torch.optim.SGD(self.parameters(), lr=0.0)

    def forward(self, sc: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return sc[..., :S] @ self.table + self.slope * action

    def twin(self, k: int, state: int, action: float) -> torch.Tensor:
        """Head ``k`` at one state and action, by hand."""
        return self.table[k, state] + self.slope[k, 0] * action


class TableActor(nn.Module):
    """pi(s) read from a table by the one-hot state, whatever the condition; fixed (learning rate 0)."""

    def __init__(self, actions: torch.Tensor) -> None:
        super().__init__()
        self.table = nn.Parameter(actions)  # (S, 1)
        self.optimizer = torch.optim.SGD(self.parameters(), lr=0.0)

    def forward(self, sc: torch.Tensor) -> torch.Tensor:
        return sc[..., :S] @ self.table


def known_networks(out_dim: int, seed: int) -> tuple[TableCritic, TableCritic, TableActor]:
    """Critic, target critic (with other outputs) and actor with fixed, known outputs."""
    g = torch.Generator().manual_seed(seed)
    tables = [TableCritic(2 * torch.randn(2, S, out_dim, generator=g), torch.randn(2, 1, out_dim, generator=g))
              for _ in range(2)]
    return tables[0], tables[1], TableActor(torch.rand(S, 1, generator=g) * 1.8 - 0.9)


def ring_batch(states: list[int], windows: list[list[int]], discounts: list[list[float]],
               valid: list[list[bool]]) -> TransitionBatch:
    """A batch of one-hot states s with their later states s_{t+1..t+n} (n = window length)."""
    later = STATES[torch.tensor(windows).T]  # (n, B, S)
    obs, d = STATES[states], torch.tensor(discounts).T
    actions = torch.zeros(len(states), 1)
    return TransitionBatch(obs, actions, later[0], d[0], later[0], later, d, torch.tensor(valid).T)


# Per sample: (s, s', the discount of s'), and the target's known parts: the bootstrap weight and state.
SAMPLES = [
    (0, 1, 1.0, GAMMA, 1),
    (1, 2, 1.0, GAMMA, 2),
    (3, 4, 1.0, GAMMA, 4),
    (2, 3, 0.0, 0.0, None),  # s' terminal: phi(s') alone
    (2, 3, 1.0, GAMMA, 3),
]


def test_usfa_target_and_actor_loss_take_the_lower_twin(monkeypatch: pytest.MonkeyPatch) -> None:
    """Eq. (7) on fixed networks: the target is phi(s') + gamma psi'(s', pi(s'); w) of the twin whose
    Q = psi'.w is lower (nothing after a terminal), and the actor loss is -mean min over the twins of
    psi(s, pi(s); w).w."""
    model = ring_model(list(range(S)), target_policy_noise=0.0, target_noise_clip=0.0, tau=0.0)
    np.testing.assert_array_equal(model.features(STATES.numpy()), np.eye(S))  # phi(s) = e_s: singleton clusters
    usfa = model.policy.usfa
    usfa.critic, usfa.critic_target, usfa.actor = known_networks(S, seed=1)
    fits: list[tuple[torch.Tensor, torch.Tensor]] = []
    td_target = usfa.td_target

    def recording_target(batch: TransitionBatch, tasks: torch.Tensor, next_features: torch.Tensor) -> torch.Tensor:
        target = td_target(batch, tasks, next_features)
        fits.append((tasks, target))
        return target

    monkeypatch.setattr(usfa, "td_target", recording_target)
    states, next_states, discounts, boot, boot_states = zip(*SAMPLES)
    logs = model._usfa_step(ring_batch(list(states), [[s] for s in next_states], [[d] for d in discounts],
                                       [[True]] * len(states)))
    [(w, target)] = fits

    def psi(critic: TableCritic, k: int, state: int) -> torch.Tensor:  # the SC head: softmax / (1 - gamma)
        action = float(usfa.actor.table[state, 0])
        return torch.softmax(critic.twin(k, state, action), -1) / (1 - GAMMA)

    with torch.no_grad():
        expected, lower_twins = [], set()
        for b, (next_state, weight, state) in enumerate(zip(next_states, boot, boot_states)):
            value = STATES[next_state]
            if state is not None:
                q = [float(psi(usfa.critic_target, k, state) @ w[b]) for k in (0, 1)]
                lower = 0 if q[0] < q[1] else 1
                assert abs(q[0] - q[1]) > 1e-3, "no near-tie that a rounding could flip"
                lower_twins.add(lower)
                value = value + weight * psi(usfa.critic_target, lower, state)
            expected.append(value)
        torch.testing.assert_close(target, torch.stack(expected))
        q_now = torch.tensor([[float(psi(usfa.critic, k, s) @ w[b]) for b, s in enumerate(states)] for k in (0, 1)])
    assert lower_twins == {0, 1}, "each twin is the lower one for some sample"
    assert set(q_now.argmin(0).tolist()) == {0, 1} and float((q_now[0] - q_now[1]).abs().mean()) > 0.1
    torch.testing.assert_close(logs["actor_loss"], -q_now.min(0).values.mean())


def test_goal_reacher_target_and_actor_loss_take_the_lower_twin() -> None:
    """The goal reacher's TD3 target -1 + gamma Q'(s', pi(s'; g); g) and actor loss -mean Q(s, pi(s; g); g)
    both take the twin with the lower Q (on fixed networks, s' reaching g or terminal ending the episode)."""
    reacher = GoalReacher(S, 1, hidden_dim=8, branch_dim=4, gamma=GAMMA, target_policy_noise=0.0,
                          target_noise_clip=0.0)
    reacher.critic, reacher.critic_target, reacher.actor = known_networks(1, seed=0)
    batch = ring_batch([0, 1, 2, 3, 3, 1], [[1], [2], [3], [4], [4], [2]], [[1.0]] * 5 + [[0.0]], [[True]] * 6)
    goals = STATES[[4, 0, 1, 2, 4, 0]]  # sample 4 reaches its goal, sample 5 a terminal

    def q(critic: TableCritic, k: int, state: int) -> float:
        return float(critic.twin(k, state, float(reacher.actor.table[state, 0]))) + reacher.q_init

    with torch.no_grad():
        target = reacher.td_target(batch, goals)
        boot = [[q(reacher.critic_target, k, s) for s in (1, 2, 3, 4)] for k in (0, 1)]
    lower = np.minimum(*boot)
    assert np.abs(np.subtract(*boot)).min() > 0.1 and len(set(np.argmin(boot, 0))) == 2, "each twin lower somewhere"
    np.testing.assert_allclose(target.numpy(), [*(-1 + GAMMA * lower), -1.0, -1.0], rtol=1e-6)

    logs = reacher.train_step(batch)  # goals resampled: the critic's outputs depend on s alone
    with torch.no_grad():
        now = np.array([[q(reacher.critic, k, s) for s in (0, 1, 2, 3, 3, 1)] for k in (0, 1)])
    assert np.abs(now[0] - now[1]).mean() > 0.1 and len(set(np.argmin(now, 0))) == 2
    assert float(logs["goal_actor_loss"]) == pytest.approx(-now.min(0).mean(), rel=1e-6)


@pytest.mark.parametrize("centres", [list(range(S)), [0, 2, 4]], ids=["singleton", "coarse"])
def test_observation_1_psi_is_the_successor_representation(centres: list[int]) -> None:
    """Observation 1: psi learned by the model's own USFA update (Eq. 7, 1,000 steps) is the ring's
    successor representation summed over each cluster, psi(s, C_i) = sum_{s' in C_i} SR(s, s'): with
    singleton clusters the SR itself. Within 0.05 visits (1% of the 1/(1 - gamma) = 5 a row holds), for
    several tasks (they all share P here)."""
    model = ring_model(centres, learning_rate=3e-3, tau=0.1)
    clusters = model.cluster(STATES.numpy())
    np.testing.assert_array_equal(clusters[centres], np.arange(len(centres)))
    assert len(centres) == S or np.bincount(clusters).max() > 1, "a coarse partition merges states"
    expected = successor_representation() @ np.eye(len(centres))[clusters]  # per-cluster sums of the SR
    model.learn(1_000)
    tasks = normalize_task(torch.randn(3, len(centres), generator=torch.Generator().manual_seed(1)), center=True)
    for w in tasks.numpy():
        np.testing.assert_allclose(model.successor_clusters(STATES.numpy(), task=w), expected, rtol=0, atol=0.05)


def test_infer_task_averages_the_rewards_of_each_cluster(rng: np.random.Generator) -> None:
    """Eq. (10): w_i is the mean reward of the samples in cluster i, on a known partition (noisy copies of
    the cluster centres' states); an empty cluster gets the mean of the others; then centred, on the sphere."""
    model = ring_model(list(range(S)))
    members = np.repeat([0, 1, 2, 3], [3, 5, 1, 7])  # cluster 4 has no sample
    obs = (STATES.numpy()[members] + 0.01 * rng.standard_normal((len(members), S))).astype(np.float32)
    np.testing.assert_array_equal(model.cluster(obs), members)
    rewards = rng.standard_normal(len(members))
    means = np.array([rewards[members == i].mean() for i in range(4)])
    raw = np.append(means, means.mean())
    np.testing.assert_allclose(model.infer_task(obs, rewards, normalize=False), raw, rtol=1e-5)
    centred = raw - raw.mean()
    np.testing.assert_allclose(model.infer_task(obs, rewards), np.sqrt(S) * centred / np.linalg.norm(centred),
                               rtol=1e-5)


def test_task_from_occupancy_recovers_the_models_own_occupancies() -> None:
    """Eq. (11): given the visits psi(s0, pi(s0; w0); w0) that the model predicts for a task w0 (as shares:
    rescaled to 1/(1 - gamma) inside), gradient descent from a task 10 to 56 degrees away finds a w on the
    sphere, centred as the training tasks are, whose predicted visits match them within 0.05 (1% of a row),
    and leaves the model untouched.

    The model is at initialisation: w -> psi is then a smooth, non-trivial map (after training on this
    ring, whose dynamics ignore the action, psi would not depend on w at all). w itself is not identifiable:
    other tasks predict the same visits (the map is not injective), so only the visits are compared."""
    model = ring_model(list(range(S)))
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    g = torch.Generator().manual_seed(0)
    s0 = STATES[0].numpy()
    for _ in range(5):
        w0 = normalize_task(torch.randn(S, generator=g), center=True)
        start = normalize_task(w0 + torch.randn(S, generator=g), center=True).numpy()
        visits = model.successor_clusters(s0, task=w0.numpy())[0]
        model.set_task(start)
        w = model.task_from_occupancy(s0, visits * (1 - GAMMA))
        error = np.abs(model.successor_clusters(s0, task=w)[0] - visits).sum()
        assert np.linalg.norm(w) == pytest.approx(np.sqrt(S), rel=1e-5) and abs(w.sum()) < 1e-5  # as training tasks
        assert error < 0.05 and error < 0.25 * np.abs(model.successor_clusters(s0, task=start)[0] - visits).sum()
    for k, v in model.policy.state_dict().items():
        torch.testing.assert_close(v, before[k], msg=k)


def test_td3_bc_actor_loss_is_the_normalised_q_plus_behaviour_cloning(tmp_path: Any) -> None:
    """TD3+BC (Fujimoto & Gu, 2021): -alpha Q / mean|Q| + ||mu(s) - a||^2 on the lower twin; with alpha 0 the
    actor fits the dataset's actions; the study's ``bc_alpha`` reaches the USFA and survives save/load."""
    torch.manual_seed(0)
    actor = nn.Sequential(nn.Linear(8, 2), nn.Tanh())  # one-hot inputs: any 8 actions in (-1, 1) are reachable
    critic = nn.Linear(2, 2)  # the twin Q of the action
    states, data_actions = torch.eye(8), torch.rand(8, 2) * 1.6 - 0.8
    batch = TransitionBatch(states, data_actions, states, torch.ones(8), states)

    def usfa(alpha: float) -> LeverUSFA:
        return LeverUSFA(obs_dim=8, task_dim=2, action_dim=2, hidden_dim=8, branch_dim=4, bc_alpha=alpha)

    def loss_of(alpha: float) -> torch.Tensor:
        mu, q = policy_q(actor, critic, states, lambda actions: critic(actions).T, (0.0, 0.0))
        return usfa(alpha).actor_loss(q.min(0).values, mu, batch)

    with torch.no_grad():
        mu = actor(states)
        lower = critic(mu).T.min(0).values
        expected = -2.5 * lower.mean() / lower.abs().mean() + (mu - data_actions).pow(2).mean()
    assert torch.isclose(loss_of(2.5), expected)
    optimizer = torch.optim.Adam(actor.parameters(), lr=0.05)
    for _ in range(500):
        optimize(loss_of(0.0), optimizer)
    assert (actor(states) - data_actions).abs().max() < 0.02
    model = ring_model(list(range(S)), bc_alpha=2.5)
    model.learn(4)
    assert model.policy.usfa.bc_alpha == 2.5
    model.save(tmp_path / "bc")
    assert LeverSCTD3.load(tmp_path / "bc", dataset=ring_dataset()).policy.usfa.bc_alpha == 2.5


def test_conservative_psi_penalty_is_cql_on_psi_dot_w(tmp_path: Any) -> None:
    """CQL(H) on Q = psi.w: log(2n) per twin for a psi that ignores the action (the logsumexp of 2n equal
    values); training on it lowers Q away from the data's action; the study's ``cql_alpha`` survives save/load."""
    torch.manual_seed(0)
    usfa = LeverUSFA(obs_dim=8, task_dim=2, action_dim=2, hidden_dim=8, branch_dim=4, cql_alpha=1.0, cql_actions=3)
    states = torch.eye(8)
    tasks = torch.tensor([[1.0, 0.0]]).expand(8, -1)
    sw = torch.cat([states, tasks], -1)
    batch = TransitionBatch(states, torch.zeros(8, 2), states, torch.ones(8), states)
    with torch.no_grad():
        for twin in usfa.critic.parameters():
            twin.zero_()  # psi uniform over the two clusters whatever the action: Q = 0.5 / (1 - gamma) everywhere
    q = 0.5 / (1.0 - usfa.gamma)
    assert float(usfa.conservative_penalty(sw, batch).detach()) == pytest.approx(2 * np.log(6) / q, rel=1e-5)
    torch.manual_seed(0)
    usfa = LeverUSFA(obs_dim=8, task_dim=2, action_dim=2, hidden_dim=16, branch_dim=8, cql_alpha=1.0, cql_actions=8)
    away = torch.full((64, 2), 0.9)

    def gap() -> float:
        with torch.no_grad():
            return float((usfa.q_values(sw.repeat(8, 1), away) - usfa.q_values(sw, batch.actions).repeat(1, 8)).mean())

    before = gap()
    for _ in range(200):
        optimize(usfa.conservative_penalty(sw, batch), usfa.critic.optimizer)
    assert gap() < before - 1.0
    model = ring_model(list(range(S)), cql_alpha=0.5)
    model.learn(4)
    assert model.policy.usfa.cql_alpha == 0.5
    model.save(tmp_path / "cql")
    assert LeverSCTD3.load(tmp_path / "cql", dataset=ring_dataset()).policy.usfa.cql_alpha == 0.5


def test_psi_that_sees_features_reads_the_state_cluster(tmp_path: Any) -> None:
    """``psi_sees_features``: psi's heads take [s, phi(s), w], so moving the clusters changes psi at a fixed state
    (a plain psi ignores them); the actor still takes [s, w]; the lever trains and survives save/load."""
    def psi_moves_with_clusters(model: SCTD3) -> bool:
        sw = torch.cat([STATES, torch.full((S, 2), 0.5)], -1)
        with torch.no_grad():
            before = model.policy.successor(sw, torch.zeros(S, 1))
            model.policy.clusterer.centers.copy_(model.policy.clusterer.centers.flip(0))  # swap the two clusters
            return not torch.allclose(model.policy.successor(sw, torch.zeros(S, 1)), before)

    model = ring_model([0, 2], psi_sees_features=True)
    usfa = model.policy.usfa
    assert usfa.critic.pre_sc[0].in_features == S + 2 + 2 and usfa.actor.pre_sc[0].in_features == S + 2
    model.learn(4)
    model.save(tmp_path / "phi")
    loaded = LeverSCTD3.load(tmp_path / "phi", dataset=ring_dataset())
    sw = torch.cat([STATES, torch.full((S, 2), 0.5)], -1)
    with torch.no_grad():
        torch.testing.assert_close(loaded.policy.successor(sw, torch.zeros(S, 1)),
                                   model.policy.successor(sw, torch.zeros(S, 1)))
    assert psi_moves_with_clusters(model) and not psi_moves_with_clusters(ring_model([0, 2]))
