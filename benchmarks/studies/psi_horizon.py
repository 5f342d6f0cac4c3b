"""How far from a goal does psi still tell the way? The maze's 20 goals, psi's preference by distance to the goal.

The plain SC policy's success falls with the goal's distance from the start (``results/learning_curves/
goal_distance.md``), and psi, not the actor, is what values the wrong actions (``results/psi_greedy/``). This
study asks where, by distance, psi stops ranking actions. At ``--states`` dataset states per goal it compares
two actions of unit norm, along the route to the goal through the free space (the descent of the geodesic
distance field, on the maze's grid graph, one of its 8 moves) and the opposite one, by Q(s, a; w) =
psi(s, a; w).w (the twins' mean), with w the goal task as the evaluation infers it. Next to a wall the opposite
action may push into it, an easy comparison: the share that prefers the route is an upper bound on how well psi
ranks actions there. Beside that preference: pi(s; w)'s cosine with the route,
how far psi's twin heads disagree on that preference (a scale of its error that, unlike the TD error at the
data's action, bears on the difference between two actions), Q's spread over uniform actions and psi's TD error
at the data's action (as ``psi_greedy.action_gap``).

A psi that knows the way prefers the route at every distance. Where its preference falls towards a coin toss
(50%), the value of arriving sooner, which shrinks under the discount (as gamma^steps for a fixed gain in time),
no longer stands out of psi's errors. The distance in env steps is
the geodesic over the dataset's fast per-step displacement (``maze_goal_distance.dataset_speed``).

Run: ``OMP_NUM_THREADS=1 python benchmarks/studies/psi_horizon.py --model runs/maze_ckpt/seed1_40k.zip
--dataset data/zero_shot/point_mass_maze_ou_200000-70b0da60 --label seed1_40k`` (a minute on one core).
Writes ``results/psi_horizon/<label>.json`` and the README over every json there, with a figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch
from checkpoint_study import add_checkpoint_arguments, commands_and_machines, load_checkpoint, provenance, save_row
from maze_goal_distance import dataset_speed
from psi_greedy import GOALS, q_spread_and_error

import sc_envs
from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.io import write_text
from sb3_sc.evaluation import infer_from_dataset
from sb3_sc.experiments.provenance import revision_label
from sc_envs import point_mass_maze

RESULTS = Path(__file__).resolve().parents[2] / "results" / "psi_horizon"
BIN_STEPS = 50  # the width of a distance bin, in env steps


def route_directions(graph: Any, target: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic distance (N,) from each point to ``target`` and the unit direction (N, 2) that descends it: towards
    the free neighbouring cell nearest to the target (8-connected, as the grid graph's moves)."""
    field = graph.distances(graph.node(target[None]))[0]
    nodes = graph.node(xy)
    adjacency = graph.graph.tocsr()
    step = np.zeros((len(nodes), 2))
    for i, node in enumerate(nodes):
        neighbours = adjacency.indices[adjacency.indptr[node]:adjacency.indptr[node + 1]]
        if len(neighbours) and field[neighbours].min() < field[node]:
            step[i] = graph.centers[neighbours[np.argmin(field[neighbours])]] - graph.centers[node]
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    return field[nodes], np.divide(step, norm, out=np.zeros_like(step), where=norm > 0)


@torch.no_grad()
def goal_states(model: SCTD3, w: np.ndarray, graph: Any, target: np.ndarray, states: int,
                candidates: int) -> dict[str, np.ndarray]:
    """Per dataset state: geodesic to the target, Q(route) - Q(against the route) (twins' mean) and how far the
    twins disagree on it, pi's cosine with the route, Q's spread over actions and psi's TD error."""
    batch = model._sample_batch(states)
    task = torch.as_tensor(w, dtype=torch.float32).expand(states, -1)
    distance, route = route_directions(graph, target, batch.observations[:, :2].cpu().numpy().astype(np.float64))
    sw = torch.cat([batch.observations, task], -1)
    toward = torch.as_tensor(route, dtype=torch.float32)
    usfa = model.policy.usfa
    twins = usfa.q_values(sw, toward) - usfa.q_values(sw, -toward)  # (2, B): each twin's preference
    pi = usfa.actor(sw).cpu().numpy()
    cosine = (pi * route).sum(1) / np.maximum(np.linalg.norm(pi, axis=1), 1e-8)
    spread, error = q_spread_and_error(model, task, batch, candidates)
    keep = (np.linalg.norm(route, axis=1) > 0) & np.isfinite(distance)  # off the target's own cell, reachable
    return {"distance": distance[keep], "preference": twins.mean(0).cpu().numpy()[keep],
            "twin_gap": (twins[0] - twins[1]).abs().cpu().numpy()[keep], "cosine": cosine[keep],
            "spread": spread.cpu().numpy()[keep], "td_error": error.cpu().numpy()[keep]}


def by_distance(per_state: dict[str, np.ndarray], speed: float) -> list[dict[str, float]]:
    """Pool the states of every goal into bins of ``BIN_STEPS`` env steps to the goal."""
    steps = per_state["distance"] / speed
    rows = []
    for start in range(0, int(steps.max()) + 1, BIN_STEPS):
        inside = (steps >= start) & (steps < start + BIN_STEPS)
        if inside.sum() < 100:  # too few states to say a share
            continue
        pick = {key: values[inside] for key, values in per_state.items()}
        rows.append({"from": start, "to": start + BIN_STEPS, "states": int(inside.sum()),
                     "prefers_route": float(np.mean(pick["preference"] > 0)),
                     "preference": float(np.mean(pick["preference"])),
                     "preference_abs": float(np.mean(np.abs(pick["preference"]))),
                     "twin_gap": float(np.mean(pick["twin_gap"])),
                     "pi_cosine": float(np.mean(pick["cosine"])), "spread": float(np.mean(pick["spread"])),
                     "td_error": float(np.mean(pick["td_error"]))})
    return rows


def measure(model: SCTD3, data: OfflineDataset, states: int, candidates: int, seed: int) -> dict[str, Any]:
    graph = sc_envs.geometry("point_mass_maze").grid_graph(100)
    pooled: dict[str, list[np.ndarray]] = {}
    for goal in GOALS:
        w = infer_from_dataset(model, goal, seed=seed)
        target = np.asarray(point_mass_maze.task_target(goal), dtype=np.float64)
        for key, values in goal_states(model, w, graph, target, states, candidates).items():
            pooled.setdefault(key, []).append(values)
    speed = dataset_speed(data)
    return {"gradient_steps": int(model._n_updates), "gamma": float(model.gamma), "speed": speed,
            "bins": by_distance({key: np.concatenate(values) for key, values in pooled.items()}, speed)}


def report(rows: dict[str, dict[str, Any]]) -> str:
    lines = ["# How far from a goal does psi still tell the way? (the maze's 20 goals)", "",
             "At dataset states, pooled over the 20 goals and binned by the geodesic distance to the goal in env "
             "steps: how often Q(s, a; w) = psi(s, a; w).w prefers a unit action along the route to the goal over "
             "the opposite one, the mean of that preference Q(route) - Q(against) and of its size, how far psi's "
             "two twins disagree on it (|their preferences' difference|), pi(s; w)'s cosine with the route, Q's "
             "spread over 32 uniform actions and psi's TD error |Q - Eq. (7)'s target . w| at the data's action "
             "(`benchmarks/studies/psi_horizon.py` says why). A psi that knows the way prefers the route at every "
             "distance; 50% is a coin toss.", ""]
    for name, row in sorted(rows.items(), key=lambda item: (item[1]["gradient_steps"], item[0])):
        lines += [f"## {name} ({row['gradient_steps']:,} gradient steps, gamma {row['gamma']}, "
                  f"commit {revision_label(row['commit'])})", "",
                  "| steps to the goal | gamma^steps | states | psi prefers the route | Q(route) - Q(against) "
                  "| its size | twins disagree by | pi's cosine with the route | Q's spread over actions "
                  "| psi's TD error |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for b in row["bins"]:
            lines.append(f"| {b['from']}-{b['to']} | {row['gamma'] ** ((b['from'] + b['to']) / 2):.3f} | "
                         f"{b['states']} | {100 * b['prefers_route']:.0f}% | {b['preference']:.2f} | "
                         f"{b['preference_abs']:.2f} | {b['twin_gap']:.2f} | {b['pi_cosine']:.2f} | "
                         f"{b['spread']:.2f} | {b['td_error']:.2f} |")
        lines.append("")
    lines.append("![psi's preference by distance](psi_horizon.png)")
    return "\n".join(lines + commands_and_machines(rows)) + "\n"


def plot(rows: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, middle_ax, right) = plt.subplots(1, 3, figsize=(17, 3.8))
    for name, row in sorted(rows.items(), key=lambda item: (item[1]["gradient_steps"], item[0])):
        middle = np.array([(b["from"] + b["to"]) / 2 for b in row["bins"]])
        left.plot(middle, [100 * b["prefers_route"] for b in row["bins"]], marker="o", label=name)
        middle_ax.plot(middle, [b["pi_cosine"] for b in row["bins"]], marker="o", label=name)
        line, = right.plot(middle, [b["preference_abs"] for b in row["bins"]], marker="o",
                           label=f"{name}: |preference|")
        right.plot(middle, [b["twin_gap"] for b in row["bins"]], ls="--", color=line.get_color(),
                   label=f"{name}: twins disagree by")
    if len(middle) > 1:  # the decay the discount alone gives a fixed gain of arriving sooner, through the last row's
        scale = row["bins"][1]["preference_abs"] / row["gamma"] ** middle[1]  # second bin
        right.plot(middle, scale * row["gamma"] ** middle, color="grey", lw=0.8, label="gamma^steps (scaled)")
    left.axhline(50, color="grey", lw=0.8)
    left.set_ylabel("states where psi prefers the route (%)")
    middle_ax.axhline(0, color="grey", lw=0.8)
    middle_ax.set_ylabel("pi(s; w)'s cosine with the route")
    right.set_ylabel("Q units")
    right.set_yscale("log")
    for ax in (left, middle_ax, right):
        ax.set_xlabel("env steps to the goal (geodesic)")
    left.legend(fontsize=7)
    middle_ax.legend(fontsize=7)
    right.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside: the lines fill the panel
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_checkpoint_arguments(parser)
    parser.add_argument("--states", type=int, default=1024, help="dataset states per goal")
    args = parser.parse_args()
    model = load_checkpoint(args)
    row = provenance("psi_horizon.py", args, f"--states {args.states}")
    row.update(dataset_digest=model.dataset.digest(), **measure(model, model.dataset, args.states, 32, args.seed))
    rows = save_row(RESULTS, row["checkpoint"], row)
    plot(rows, RESULTS / "psi_horizon.png")
    text = report(rows)
    write_text(RESULTS / "README.md", text)
    print(text)


if __name__ == "__main__":
    main()
