"""The reward-approximation study (paper Section 5.2, Figure 8) with wall-following rewards.

Reward families of the position (x, y) on a 2-D maze, each drawn at random (seeded):

- ``goal``: a truncated Gaussian at each evaluation goal (the maze's own goal reward; PointMaze: cell centres);
- ``trajectory``: rewards along a shortest path between two random free points, rising towards its end;
- ``gaussians``: sums of 2-20 Gaussians with random means, widths and weights in [-1, 1];
- ``smooth``: random combinations of linear, trigonometric and exponential maps of the position;
- ``wall_gauss`` and ``wall_geodesic``: exp(-(g / 0.12)^2) and -g for the geodesic distance g from a
  source 0.02-0.06 from a wall.

Lengths are in four-room-maze units; on PointMaze one maze cell (1.0) takes the part of a four-room
room (0.29), so they are multiplied by :func:`length_scale`.

Feature sets at each d: ``sc``, the one-hot K-Means clusters of a model's latent varphi(s) (the
minpath latent of SC+Minpath); ``xy``, one-hot K-Means cells of (x, y); ``laplacian``, a Laplacian
encoder (Wu et al., 2019) of dimension d trained on the same dataset; and ``model``, the model's own
clusters as trained (d = its ``n_clusters``), when it has them. Each reward gets its best
linear fit min_w sum_s (r(s) - phi(s).w)^2 (the paper's, no intercept) over two state sets: a
uniform grid of free maze states (velocity 0) and dataset states. For the clusterings the
Theorem 1 bound (Eq. 4) is computed on the grid with the geodesic metric.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

import sc_envs
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.io import write_json, write_text
from sb3_sc.common.sampler import TransitionSampler
from sb3_sc.experiments.scores import stratified_bootstrap
from sb3_sc.features import FeatureContext, LaplacianEncoder
from sc_envs import point_mass_maze, pointmaze
from sc_envs.geometry import GridGraph, MazeGeometry
from sc_envs.tolerance import tolerance

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3

Reward = Callable[[np.ndarray], np.ndarray]  # positions (N, 2) -> rewards (N,)

FAMILIES = ("goal", "trajectory", "gaussians", "smooth", "wall_gauss", "wall_geodesic")
FEATURE_SETS = ("sc", "xy", "laplacian")
CLUSTERED = ("sc", "xy")
STATE_SETS = ("grid", "data")
FOUR_ROOM_ROOM = point_mass_maze.JOINT_LIMIT  # a four-room room spans 0.29 from the centre to the outer wall
GOAL_RADIUS = 0.03  # the evaluation goals' tolerance bound and margin (sc_envs.point_mass_maze.goal_reward)
TRAJECTORY_WIDTH = 0.03
GAUSSIAN_WIDTHS = (0.02, 0.1)
WALL_SOURCE_DISTANCE = (0.02, 0.06)
WALL_WIDTH = 0.12


def length_scale(domain: str) -> float:
    """Factor from four-room-maze lengths to ``domain``'s (1 on the four-room maze)."""
    if domain == "point_mass_maze":
        return 1.0
    if domain.startswith("pointmaze-"):
        return 1.0 / FOUR_ROOM_ROOM
    raise ValueError(f"the reward-MSE study needs a 2-D maze domain, got {domain!r}")


@dataclass(frozen=True)
class Maze:
    """What the reward families need of a maze: its free space, a grid graph for geodesics, goals, scale."""

    geometry: MazeGeometry
    graph: GridGraph
    goals: np.ndarray
    scale: float

    @classmethod
    def of(cls, domain: str, resolution: int = 100) -> Maze:
        """The maze of ``domain`` with geodesics on a ``resolution`` grid."""
        geometry = sc_envs.geometry(domain)
        if geometry is None:
            raise ValueError(f"the reward-MSE study needs a 2-D maze domain, got {domain!r}")
        if domain == "point_mass_maze":
            goals = np.array(list(point_mass_maze.EVAL_GOALS.values()))
        else:
            name = domain.removeprefix("pointmaze-")
            goals = np.array([pointmaze.task_goal(name, t) for t in pointmaze.tasks(name)])
        return cls(geometry, geometry.grid_graph(resolution), goals, length_scale(domain))

    def geodesic_from(self, source: np.ndarray) -> Reward:
        """xy -> geodesic distance from ``source`` (2,) on the grid graph."""
        dist = self.graph.distances(self.graph.node(source))[0]
        return lambda xy: dist[self.graph.node(xy)]


# --- reward families -----------------------------------------------------------------------------


def goal_rewards(maze: Maze, rng: np.random.Generator, n: int) -> list[Reward]:
    """Truncated Gaussians tolerance(|xy - goal|, (0, 0.03), margin 0.03) at the maze's goals (all of
    them when there are at most ``n``, else ``n`` drawn without replacement)."""
    goals = maze.goals if len(maze.goals) <= n else maze.goals[rng.choice(len(maze.goals), n, replace=False)]
    radius = GOAL_RADIUS * maze.scale

    def reward(goal: np.ndarray) -> Reward:
        return lambda xy: tolerance(np.linalg.norm(xy - goal, axis=-1), 0.0, radius, margin=radius)

    return [reward(g) for g in goals]


def trajectory_rewards(maze: Maze, rng: np.random.Generator, n: int) -> list[Reward]:
    """max_p t_p exp(-(|xy - p| / 0.03)^2) over the points p of a shortest path between two random free
    points, t_p in [0, 1] the fraction of the path's length covered at p: rewards rise towards the goal."""
    width = TRAJECTORY_WIDTH * maze.scale

    def along(points: np.ndarray) -> Reward:
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
        progress = np.concatenate([[0.0], np.cumsum(steps)]) / max(float(steps.sum()), 1e-12)
        return lambda xy: (progress * np.exp(-((xy[:, None] - points[None]) ** 2).sum(-1) / width**2)).max(1)

    out = []
    for _ in range(n):
        start, goal = maze.graph.node(maze.geometry.sample_free(rng, 2))
        out.append(along(maze.graph.centers[maze.graph.path(int(start), int(goal))]))
    return out


def gaussian_rewards(maze: Maze, rng: np.random.Generator, n: int) -> list[Reward]:
    """sum_j w_j exp(-|xy - mu_j|^2 / (2 sigma_j^2)), 2-20 terms, mu_j free, sigma_j in [0.02, 0.1], w_j in [-1, 1]."""

    def mixture(mu: np.ndarray, sigma: np.ndarray, weight: np.ndarray) -> Reward:
        return lambda xy: (weight * np.exp(-((xy[:, None] - mu[None]) ** 2).sum(-1) / (2 * sigma**2))).sum(1)

    out = []
    for _ in range(n):
        k = int(rng.integers(2, 21))
        out.append(mixture(maze.geometry.sample_free(rng, k), rng.uniform(*GAUSSIAN_WIDTHS, size=k) * maze.scale,
                           rng.uniform(-1, 1, size=k)))
    return out


def smooth_rewards(maze: Maze, rng: np.random.Generator, n: int) -> list[Reward]:
    """a.u + c sin(f1 u1 + p1) cos(f2 u2 + p2) + e exp(b.u) for u the position rescaled to [-1, 1]^2,
    coefficients a, b, c, e in [-1, 1], frequencies f in [1, 2 pi], phases p in [0, 2 pi]."""
    box = maze.geometry.bounds
    center = np.array([(box.x_min + box.x_max) / 2, (box.y_min + box.y_max) / 2])
    half = np.array([(box.x_max - box.x_min) / 2, (box.y_max - box.y_min) / 2])

    def smooth(a: np.ndarray, b: np.ndarray, c: float, e: float, f: np.ndarray, p: np.ndarray) -> Reward:
        def reward(xy: np.ndarray) -> np.ndarray:
            u = (xy - center) / half
            return u @ a + c * np.sin(f[0] * u[:, 0] + p[0]) * np.cos(f[1] * u[:, 1] + p[1]) + e * np.exp(u @ b)

        return reward

    return [smooth(rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)),
                   rng.uniform(1, 2 * np.pi, 2), rng.uniform(0, 2 * np.pi, 2)) for _ in range(n)]


def wall_sources(maze: Maze, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` free points (n, 2) at 0.02-0.06 (scaled) from the nearest wall, uniform among such points."""
    low, high = (x * maze.scale for x in WALL_SOURCE_DISTANCE)
    out = np.empty((0, 2))
    while len(out) < n:
        cand = maze.geometry.sample_free(rng, 20 * n)
        dist = maze.geometry.wall_distance(cand)
        out = np.concatenate([out, cand[(dist >= low) & (dist <= high)]])
    return out[:n]


def wall_gauss_rewards(maze: Maze, rng: np.random.Generator, n: int) -> list[Reward]:
    """exp(-(g / 0.12)^2) for the geodesic distance g from a source near a wall."""
    width = WALL_WIDTH * maze.scale

    def bump(g: Reward) -> Reward:
        return lambda xy: np.exp(-((g(xy) / width) ** 2))

    return [bump(maze.geodesic_from(s)) for s in wall_sources(maze, rng, n)]


def wall_geodesic_rewards(maze: Maze, rng: np.random.Generator, n: int) -> list[Reward]:
    """-g (in four-room units: g / scale) for the geodesic distance g from a source near a wall."""

    def negative(g: Reward) -> Reward:
        return lambda xy: -g(xy) / maze.scale

    return [negative(maze.geodesic_from(s)) for s in wall_sources(maze, rng, n)]


FAMILY_DRAWS: dict[str, Callable[[Maze, np.random.Generator, int], list[Reward]]] = {
    "goal": goal_rewards, "trajectory": trajectory_rewards, "gaussians": gaussian_rewards,
    "smooth": smooth_rewards, "wall_gauss": wall_gauss_rewards, "wall_geodesic": wall_geodesic_rewards,
}


# --- features and fits ---------------------------------------------------------------------------


def kmeans(points: np.ndarray, k: int, seed: int = 0, iterations: int = 50) -> np.ndarray:
    """Centres (k, n) of Lloyd's K-Means on ``points`` (N, n), k-means++ initialisation.

    A cluster left empty keeps its centre.
    """
    x = torch.as_tensor(np.asarray(points), dtype=torch.float64)
    if len(x) < k:
        raise ValueError(f"K-Means with k={k} needs at least {k} points, got {len(x)}")
    generator = torch.Generator().manual_seed(seed)
    chosen = [int(torch.randint(len(x), (1,), generator=generator))]
    nearest = ((x - x[chosen[0]]) ** 2).sum(-1)
    for _ in range(k - 1):  # k-means++: each next centre drawn with probability ~ squared distance
        i = int(torch.multinomial(nearest.clamp_min(0) + 1e-30, 1, generator=generator))
        chosen.append(i)
        nearest = torch.minimum(nearest, ((x - x[i]) ** 2).sum(-1))
    centers = x[chosen].clone()
    for _ in range(iterations):
        assign = torch.cdist(x, centers).argmin(-1)
        counts = torch.bincount(assign, minlength=k).unsqueeze(-1)
        sums = torch.zeros_like(centers).index_add_(0, assign, x)
        moved = torch.where(counts > 0, sums / counts.clamp_min(1), centers)
        if torch.equal(moved, centers):
            break
        centers = moved
    return centers.numpy()


def assign(points: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """(N,) index of the nearest centre of each point."""
    return torch.cdist(torch.as_tensor(points, dtype=torch.float64),
                       torch.as_tensor(centers, dtype=torch.float64)).argmin(-1).numpy()


def cluster_fit(labels: np.ndarray, rewards: np.ndarray) -> np.ndarray:
    """Best one-hot-linear fit: each state's cluster mean of ``rewards`` (w_i = mean of C_i, proof of Theorem 1).

    :param labels: (N,) cluster ids
    :param rewards: (R, N) rewards, one row per reward
    :return: (R, N) fitted rewards
    """
    _, inverse, counts = np.unique(labels, return_inverse=True, return_counts=True)
    sums = np.zeros((len(rewards), len(counts)))
    np.add.at(sums.T, inverse, rewards.T)
    return (sums / counts)[:, inverse]


def linear_fit(features: np.ndarray, rewards: np.ndarray) -> np.ndarray:
    """Best linear fit phi(s).w by least squares, min_w sum_s (r(s) - phi(s).w)^2 (Section 5.2).

    :param features: (N, d)
    :param rewards: (R, N)
    :return: (R, N) fitted rewards
    """
    w, *_ = np.linalg.lstsq(features, rewards.T, rcond=None)
    return (features @ w).T


def partition_cost(labels: np.ndarray, delta: np.ndarray) -> float:
    """sum_i 1/|C_i| sum_{x, y in C_i} delta(x, y), Theorem 1's clustering term (Eq. 4)."""
    cost = 0.0
    for c in np.unique(labels):
        members = np.flatnonzero(labels == c)
        cost += float(delta[np.ix_(members, members)].sum()) / len(members)
    return cost


def lipschitz_constant(rewards: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Smallest K per reward with (r(x) - r(y))^2 <= K delta(x, y) for all x != y (Theorem 1's sense).

    :param rewards: (R, N)
    :param delta: (N, N) metric, zero only on the diagonal
    :return: (R,)
    """
    off = ~np.eye(len(delta), dtype=bool)
    if (delta[off] <= 0).any():
        raise ValueError("delta must be a metric: positive between distinct states")
    out = np.zeros(len(rewards))
    inv = np.where(off, 1.0 / np.where(off, delta, 1.0), 0.0)
    for k, r in enumerate(rewards):
        out[k] = float(((r[:, None] - r[None]) ** 2 * inv).max())
    return out


def theorem1_bound(labels: np.ndarray, rewards: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Right-hand side of Eq. (4) per reward, K_r sum_i 1/|C_i| sum_{x, y in C_i} delta(x, y), for the
    partition ``labels`` of the states of ``delta``: a bound on sum_s (r(s) - phi(s).w*)^2.

    :return: (R,) bounds on the sum of squared errors (divide by N for the MSE)
    """
    return lipschitz_constant(rewards, delta) * partition_cost(labels, delta)


def train_laplacian(dataset: OfflineDataset, dim: int, steps: int, batch_size: int = 256, hidden_dim: int = 256,
                    seed: int = 0) -> LaplacianEncoder:
    """A Laplacian encoder of dimension ``dim`` trained alone (no USFA) for ``steps`` batches of ``dataset``."""
    torch.manual_seed(seed)
    encoder = LaplacianEncoder(dataset.observation_rows.shape[-1], dim, hidden_dim)
    sampler = TransitionSampler(dataset.to_replay_buffer(), seed=seed)
    for _ in range(steps):
        encoder.train_step(sampler.sample(batch_size), FeatureContext())
    return encoder.eval()


# --- the study -----------------------------------------------------------------------------------


@dataclass
class StateSet:
    """Evaluation states: observations (N, obs_dim), positions (N, 2) and the rewards (R, N) per family."""

    observations: np.ndarray
    xy: np.ndarray
    rewards: dict[str, np.ndarray]


def grid_states(maze: Maze, obs_dim: int, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """The free cell centres of a ``resolution`` grid as observations (x, y, 0, ...) and the geodesic (N, N)
    between them on that grid's own graph."""
    graph = maze.geometry.grid_graph(resolution)
    obs = np.zeros((len(graph.centers), obs_dim), dtype=np.float32)
    obs[:, :2] = graph.centers
    return obs, graph.distances(np.arange(len(graph.centers)))


def _interval(statistic: Callable[..., np.ndarray], *columns: np.ndarray, seed: int = 0,
              reps: int = 5_000) -> dict[str, float]:
    """Mean-type ``statistic`` of paired per-draw ``columns`` (each (n,)) with a 95% bootstrap interval
    (draws resampled jointly, so that ratios stay paired)."""
    index = np.arange(len(columns[0]), dtype=float)[:, None]

    def on_draws(i: np.ndarray) -> np.ndarray:
        rows = i[..., 0].astype(int)
        return statistic(*(c[rows] for c in columns))

    est = stratified_bootstrap(on_draws, index, reps=reps, seed=seed)
    return {"mean": est.value, "low": est.low, "high": est.high}


def reward_mse(model: SCTD3, dataset: OfflineDataset, dims: Sequence[int] = (10, 25, 50, 100),
               families: Sequence[str] = FAMILIES, draws: int = 20, grid: int = 60, states: int = 10_000,
               fit_states: int = 20_000, laplacian_steps: int = 5_000, geodesic_resolution: int = 100,
               seed: int = 0) -> dict[str, Any]:
    """MSE of the best linear fit of each reward by each feature set at each d, on grid and dataset states.

    :param model: anything with ``latent(observations) -> (N, n)`` (an SCTD3); its clusters are refitted at each d
    :param dataset: the states to cluster, to train the Laplacian encoders on and to evaluate on (a maze's)
    :param dims: the numbers of features d
    :param families: of :data:`FAMILIES`
    :param draws: rewards drawn per family (``goal``: at most the maze's goals)
    :param grid: resolution of the uniform grid of free states (also the bound's geodesic metric)
    :param states: dataset states evaluated on (drawn at random)
    :param fit_states: dataset states that the K-Means clusterings are fitted on
    :param laplacian_steps: gradient steps of each Laplacian encoder
    :param geodesic_resolution: grid of the wall-following rewards' and trajectories' geodesics
    :param seed: seeds the draws, the clusterings and the encoders
    :return: ``rows`` (family x features x d x state set: per-draw MSE, mean and interval, the bound
        on the grid for clusterings) and ``ratios`` (sc over xy MSE, paired)
    """
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        raise ValueError(f"unknown reward families {unknown}; known: {', '.join(FAMILIES)}")
    if dataset.domain is None:
        raise ValueError("the dataset names no domain; the study needs a maze's (e.g. point_mass_maze)")
    maze = Maze.of(dataset.domain, geodesic_resolution)
    rng = np.random.default_rng(seed)
    rewards = {f: FAMILY_DRAWS[f](maze, rng, draws) for f in families}
    obs_dim = dataset.observation_rows.shape[-1]
    grid_obs, delta = grid_states(maze, obs_dim, grid)
    data_obs = dataset.next_observations[rng.choice(len(dataset), min(states, len(dataset)), replace=False)]
    fit_obs = dataset.observations[rng.choice(len(dataset), min(fit_states, len(dataset)), replace=False)]
    sets = {name: StateSet(obs, obs[:, :2].astype(np.float64),
                           {f: np.stack([r(obs[:, :2].astype(np.float64)) for r in rs]) for f, rs in rewards.items()})
            for name, obs in (("grid", grid_obs), ("data", data_obs))}
    lipschitz = {f: lipschitz_constant(sets["grid"].rewards[f], delta) for f in families}
    latent = {name: model.latent(s.observations) for name, s in sets.items()}
    fit_latent = model.latent(fit_obs)
    rows: list[dict[str, Any]] = []
    for d in dims:
        labels = {"sc": assign_sets(kmeans(fit_latent, d, seed), latent),
                  "xy": assign_sets(kmeans(fit_obs[:, :2], d, seed), {n: s.xy for n, s in sets.items()})}
        for features, by_set in labels.items():
            rows += _fit_rows(features, d, by_set, sets, lipschitz, delta, seed)
        encoder = train_laplacian(dataset, d, laplacian_steps, seed=seed + d)
        with torch.no_grad():
            lap = {n: encoder(torch.as_tensor(s.observations, dtype=torch.float32)).double().numpy()
                   for n, s in sets.items()}
        rows += _fit_rows("laplacian", d, lap, sets, lipschitz, delta, seed)
    if getattr(model, "clustering", None):  # the model's own clusters: the features its SCs are over
        own = {n: model.cluster(s.observations) for n, s in sets.items()}
        rows += _fit_rows("model", int(model.n_clusters), own, sets, lipschitz, delta, seed)
    return {"domain": dataset.domain, "dims": list(dims), "families": list(families), "draws": draws,
            "grid_states": len(grid_obs), "data_states": len(data_obs), "fit_states": len(fit_obs),
            "laplacian_steps": laplacian_steps, "seed": seed, "rows": rows, "ratios": sc_over_xy(rows, seed)}


def _fit_rows(features: str, d: int, by_set: dict[str, np.ndarray], sets: dict[str, StateSet],
              lipschitz: dict[str, np.ndarray], delta: np.ndarray, seed: int) -> list[dict[str, Any]]:
    """One row per family and state set: per-draw MSE of the best fit, its mean and interval; for a
    clustering (``by_set`` holds (N,) labels, else (N, d) features) the Theorem 1 bound on the grid."""
    clustered = by_set["grid"].ndim == 1
    cost = partition_cost(by_set["grid"], delta) if clustered else None
    rows = []
    for family in lipschitz:
        for name, s in sets.items():
            r = s.rewards[family]
            fit = cluster_fit(by_set[name], r) if clustered else linear_fit(by_set[name], r)
            mse = ((r - fit) ** 2).mean(1)
            row: dict[str, Any] = {"family": family, "features": features, "d": d, "states": name,
                                   "mse": mse.tolist(), **_interval(lambda m: m.mean(-1), mse, seed=seed)}
            if cost is not None and name == "grid":
                bound = lipschitz[family] * cost / r.shape[1]  # Eq. (4), divided by the N grid states
                row.update(bound=bound.tolist(), bound_mean=float(bound.mean()),
                           bound_holds=float((bound >= mse).mean()), partition_cost=cost)
            rows.append(row)
    return rows


def assign_sets(centers: np.ndarray, points: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Nearest-centre labels of each named point set."""
    return {name: assign(p, centers) for name, p in points.items()}


def sc_over_xy(rows: list[dict[str, Any]], seed: int = 0) -> list[dict[str, Any]]:
    """Ratio of mean MSEs, SC clusters over x-y cells, per family, d and state set, with a paired interval
    (the target: at most 0.8 on PointMaze large for the wall-following families)."""
    by_key = {(r["family"], r["features"], r["d"], r["states"]): np.asarray(r["mse"]) for r in rows}
    out = []
    for (family, features, d, states), sc in by_key.items():
        if features != "sc":
            continue
        xy = by_key[(family, "xy", d, states)]
        out.append({"family": family, "d": d, "states": states,
                    **_interval(lambda a, b: a.mean(-1) / np.maximum(b.mean(-1), 1e-300), sc, xy, seed=seed)})
    return out


# --- report ----------------------------------------------------------------------------------------


def _cell(row: dict[str, Any]) -> str:
    return f"{row['mean']:.3g} [{row['low']:.3g}, {row['high']:.3g}]"


def report_markdown(result: dict[str, Any], command: str, name: str = "reward_mse") -> str:
    """The study as markdown: MSE tables per state set, the Theorem 1 bound beside the grid MSE, SC/xy ratios."""
    dims, rows = result["dims"], result["rows"]
    index = {(r["family"], r["features"], r["d"], r["states"]): r for r in rows}
    header = "| family | features | " + " | ".join(f"d = {d}" for d in dims) + " |"
    rule = "|---|---|" + "---:|" * len(dims)
    lines = [f"# Reward approximation: {result['domain']} (paper Section 5.2, Figure 8)", "",
             f"Command: `{command}`", "",
             f"Model: `{result.get('model', '?')}`. Mean MSE of the best linear fit (least squares, no intercept) "
             f"over {result['draws']} draws per family, with a 95% bootstrap interval over the draws. States: "
             f"`grid`, {result['grid_states']} free cell centres of a uniform grid (velocity 0); `data`, "
             f"{result['data_states']} dataset states. `sc`: K-Means (d) of the model's latent, `xy`: K-Means (d) "
             f"of (x, y), both fitted on {result['fit_states']} dataset states; `laplacian`: a d-dim Laplacian "
             f"encoder trained alone for {result['laplacian_steps']} steps.", ""]
    for states in STATE_SETS:
        lines += [f"## MSE on {states} states", "", header, rule]
        for family in result["families"]:
            for features in FEATURE_SETS:
                lines.append(f"| {family} | {features} | " +
                             " | ".join(_cell(index[(family, features, d, states)]) for d in dims) + " |")
        lines.append("")
    lines += ["## Theorem 1 bound (Eq. 4) on the grid", "",
              "Per reward: K = max over grid state pairs of (r(x) - r(y))^2 / g(x, y), g the geodesic on the grid; "
              "bound = K sum_i 1/|C_i| sum_{x,y in C_i} g(x, y) / N, beside the measured MSE (means over draws; "
              "`holds`: the share of draws whose bound is >= their MSE).", "",
              "| family | features | " + " | ".join(f"d = {d}: MSE / bound (holds)" for d in dims) + " |",
              "|---|---|" + "---:|" * len(dims)]
    for family in result["families"]:
        for features in CLUSTERED:
            cells = [index[(family, features, d, "grid")] for d in dims]
            lines.append(f"| {family} | {features} | " + " | ".join(
                f"{c['mean']:.3g} / {c['bound_mean']:.3g} ({c['bound_holds']:.0%})" for c in cells) + " |")
    lines += ["", "Partition cost sum_i 1/|C_i| sum_{x,y in C_i} g(x, y) / N (geodesic compactness of the "
              "clusters on the grid):", "", "| features | " + " | ".join(f"d = {d}" for d in dims) + " |",
              "|---|" + "---:|" * len(dims)]
    for features in CLUSTERED:
        costs = [index[(result["families"][0], features, d, "grid")]["partition_cost"] / result["grid_states"]
                 for d in dims]
        lines.append(f"| {features} | " + " | ".join(f"{c:.4g}" for c in costs) + " |")
    own = {(r["family"], r["states"]): r for r in rows if r["features"] == "model"}
    if own:
        k = next(iter(own.values()))["d"]
        lines += ["", f"## The model's own clusters (d = {k}, as trained: what its SCs are over)", "",
                  "| family | grid MSE | grid bound (holds) | data MSE |", "|---|---:|---:|---:|"]
        for family in result["families"]:
            g, d_ = own[(family, "grid")], own[(family, "data")]
            lines.append(f"| {family} | {_cell(g)} | {g['bound_mean']:.3g} ({g['bound_holds']:.0%}) | {_cell(d_)} |")
    ratios = {(r["family"], r["d"], r["states"]): r for r in result["ratios"]}
    lines += ["", "## SC clusters against x-y cells: MSE(sc) / MSE(xy) (paired interval; < 1: SC better)", "",
              "| family | states | " + " | ".join(f"d = {d}" for d in dims) + " |", "|---|---|" + "---:|" * len(dims)]
    for family in result["families"]:
        for states in STATE_SETS:
            lines.append(f"| {family} | {states} | " +
                         " | ".join(_cell(ratios[(family, d, states)]) for d in dims) + " |")
    lines += ["", f"![MSE against d]({name}.png)", ""]
    return "\n".join(lines)


def plot_result(result: dict[str, Any], path: str | os.PathLike) -> Path:
    """MSE against d per family (log scale), a line per feature set (solid: grid states, dashed: dataset
    states), the model's own clusters as black markers."""
    from sb3_sc.viz.figures import pyplot, save_png

    plt = pyplot()
    families = result["families"]
    cols = min(3, len(families))
    rows_n = -(-len(families) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 3.6 * rows_n), squeeze=False, layout="constrained")
    index = {(r["family"], r["features"], r["d"], r["states"]): r for r in result["rows"]}
    dims = result["dims"]
    for ax, family in zip(axes.flat, families):
        for k, features in enumerate(FEATURE_SETS):
            for states, style in (("grid", "-"), ("data", "--")):
                cells = [index[(family, features, d, states)] for d in dims]
                mean = np.array([c["mean"] for c in cells])
                ax.plot(dims, mean, style, marker="o", ms=3, color=f"C{k}",
                        label=f"{features} ({states})")
                ax.fill_between(dims, [c["low"] for c in cells], [c["high"] for c in cells], color=f"C{k}",
                                alpha=0.1)
        for states, marker in (("grid", "*"), ("data", "x")):
            own = [r for r in result["rows"] if r["features"] == "model" and r["family"] == family
                   and r["states"] == states]
            if own:
                ax.plot([own[0]["d"]], [own[0]["mean"]], marker, color="k", label=f"model's clusters ({states})")
        ax.set_yscale("log")
        ax.set_title(family, fontsize=10)
        ax.set_xlabel("d")
        ax.set_ylabel("MSE")
    for ax in list(axes.flat)[len(families):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"reward approximation on {result['domain']}", fontsize=11)
    return save_png(fig, path)


def write_results(result: dict[str, Any], out: str | os.PathLike, command: str, name: str = "reward_mse") -> Path:
    """Write ``<out>/<name>.{json,md,png}`` (atomically); returns the markdown's path."""
    out = Path(out)
    write_json(out / f"{name}.json", {"command": command, **result})
    write_text(out / f"{name}.md", report_markdown(result, command, name))
    plot_result(result, out / f"{name}.png")
    return out / f"{name}.md"



def study_model(env_id: str, model: str | os.PathLike | None = None, dataset: str | os.PathLike | None = None,
                preset: str = "cpu", steps: int | None = None, seed: int = 0,
                runs: str | os.PathLike = "runs/reward_mse", data: str | os.PathLike = "data/reward_mse",
                device: str = "cpu", overrides: dict[str, Any] | None = None) -> tuple[SCTD3, OfflineDataset, str]:
    """The SCTD3 whose latent is studied, its dataset and where it came from.

    :param model: a trained SCTD3 zip (any features); None: train one at ``preset`` (``steps`` gradient steps,
        None: the preset's) into ``runs/<domain>_<preset>_seed<seed>`` (tagged by ``steps`` and ``overrides``),
        or reuse the one trained there
    :param overrides: preset values to override in the model trained here (e.g. ``{"features": "graph"}``)
    :param dataset: the dataset to use (default: the model's own; when training, collected into ``data``)
    :raises ValueError: when the dataset is not ``env_id``'s
    """
    from sb3_sc import pipeline
    from sb3_sc.sctd3 import SCTD3
    from sb3_sc.zoo import load_preset

    domain = sc_envs.domain_of(env_id)
    data_set = OfflineDataset.load(dataset) if dataset is not None else None
    path = Path(model) if model is not None else None
    if path is None:
        tag = f"{domain}_{preset}_seed{seed}" + (f"_{steps}steps" if steps else "")
        tag += "".join(f"_{key}-{re.sub(r'[^A-Za-z0-9.-]+', '', str(value))}"
                       for key, value in sorted((overrides or {}).items()))
        path = Path(runs) / tag / "model.zip"
        if not path.exists():
            if data_set is None:
                data_set = pipeline.dataset_for(env_id, load_preset(env_id, preset), Path(data) / tag, seed)
            pipeline.train(env_id, data_set, path.parent, preset=preset, steps=steps, seed=seed, device=device,
                             **(overrides or {}))
    loaded = SCTD3.load(path, dataset=data_set, device=device)
    study_data = loaded.dataset
    if study_data is None or study_data.domain != domain:
        found = None if study_data is None else study_data.domain
        raise ValueError(f"{path}: its dataset is {found!r}, not {env_id}'s ({domain!r})")
    return loaded, study_data, str(path)
