"""Latent quality of the feature learners, each trained alone on one goal reacher: Spearman rho of
||varphi(s) - varphi(g)|| (what the clusters are made of) with the geodesic, beside Euclidean distance
and the goal reacher's own distance (``benchmarks/studies/distance_quality.py``'s measures).

Per seed: the goal reacher of a trained SC model (``--models``, one per seed, e.g. the cpu models of
``zero_shot_maze.py``) or one trained here alone (``--reacher-steps`` gradient steps of SCTD3's
sequential schedule, the cpu preset's sizes); then, for each ``--features`` learner, a fresh encoder
trained for ``--encoder-steps`` on that same, frozen goal reacher. No USFA is trained. Writes
``results/latent_quality/<out>.{json,md}``.

Run: ``python benchmarks/studies/latent_quality.py --env SC/point_mass_maze-v0 --seeds 1 2 3
--models runs/zero_shot_maze/sc_seed{1,2,3}/model.zip --datasets data/maze_cpu_seed{1,2,3}``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from distance_quality import distance_quality, sample_pairs
from levers import LeverSCTD3

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.common.io import write_json, write_text

RESULTS = Path(__file__).resolve().parents[2] / "results" / "latent_quality"
# the cpu preset's SCTD3 arguments for the mazes (zoo_configs/sctd3.yml), the schedule aside
CPU = {"n_clusters": 100, "latent_dim": 50, "batch_size": 256, "learning_rate": 3e-4, "gamma": 0.99, "tau": 0.01,
       "goal_reacher_kwargs": {"goal_mix": (0.2, 0.5, 0.3)}, "policy_kwargs": {"hidden_dim": 256, "branch_dim": 128,
                                                        "encoder_hidden_dim": 256}}
MEASURES = ("latent_cross_room", "latent_all", "model_cross_room", "euclidean_cross_room", "euclidean_all")


def sequential(env_id: str, dataset: OfflineDataset, features: str, reacher_steps: int, encoder_steps: int,
               seed: int, encoder_kwargs: dict[str, Any] | None = None) -> SCTD3:
    """An SCTD3 whose sequential schedule trains the goal reacher, then the encoder, then fits the clusters once.

    :param encoder_kwargs: the encoder's arguments (SCTD3's ``features_kwargs``)"""
    return LeverSCTD3("MlpPolicy", gym.make(env_id), dataset=dataset, seed=seed, features=features,
                      phase_steps=(reacher_steps, encoder_steps, 0), features_kwargs=encoder_kwargs, **CPU)


def train_encoder(base: SCTD3 | None, env_id: str, dataset: OfflineDataset, features: str, encoder_steps: int,
                  seed: int, encoder_kwargs: dict[str, Any] | None) -> SCTD3:
    """A fresh ``features`` encoder trained for ``encoder_steps`` on ``base``'s goal reacher (copied, frozen;
    ``"temporal"`` has none and learns from the data alone: ``base`` may be None)."""
    reacher_steps = base._n_updates if base is not None else 0
    model = sequential(env_id, dataset, features, reacher_steps, encoder_steps, seed, encoder_kwargs)
    if model.policy.goal_reacher is not None:
        assert base is not None, f"features={features!r} trains on a goal reacher"  # main() checks it
        model.policy.goal_reacher.load_state_dict(base.policy.goal_reacher.state_dict())
        model._n_updates = reacher_steps  # the goal-reacher phase is done: go on with the encoder's
    model.learn(encoder_steps)
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--env", default="SC/point_mass_maze-v0")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--datasets", type=Path, nargs="+", required=True, help="one dataset folder per seed")
    parser.add_argument("--models", type=Path, nargs="+", default=None,
                        help="trained SC models whose goal reachers to use, one per seed (default: train one)")
    parser.add_argument("--reacher-steps", type=int, default=20_000,
                        help="goal-reacher steps when there are no --models (0: none, for 'temporal' alone)")
    parser.add_argument("--encoder-steps", type=int, default=10_000)
    parser.add_argument("--features", nargs="+", default=["minpath", "graph"])
    parser.add_argument("--graph-start", type=int, default=2_000, help="GraphEncoder graph_start")
    parser.add_argument("--rebuild-every", type=int, default=2_000, help="GraphEncoder rebuild_every")
    parser.add_argument("--n-cells", type=int, default=300, help="GraphEncoder n_cells")
    parser.add_argument("--graph-transitions", type=int, default=1_000_000, help="GraphEncoder max_transitions")
    parser.add_argument("--expectile", type=float, default=0.9, help="TemporalEncoder expectile")
    parser.add_argument("--temporal-tau", type=float, default=0.005, help="TemporalEncoder target Polyak rate")
    parser.add_argument("--temporal-gamma", type=float, default=None,
                        help="TemporalEncoder discount (default: the model's, 0.99); its horizon 1 / (1 - gamma)")
    parser.add_argument("--goal-dims", type=int, nargs="+", default=None,
                        help="TemporalEncoder goal_dims: the coordinates its latent reads (mazes: 0 1, the place)")
    parser.add_argument("--pairs", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=0, help="seeds the evaluation pairs")
    parser.add_argument("--out", default="latent_quality", help="results/latent_quality/<out>.{json,md}")
    parser.add_argument("--save-models", type=Path, default=None, metavar="DIR",
                        help="save each learner's model as DIR/<features>_seed<N>.zip (for reward-mse --model)")
    args = parser.parse_args()
    if len(args.datasets) != len(args.seeds) or (args.models and len(args.models) != len(args.seeds)):
        raise SystemExit("--datasets (and --models) need one entry per seed")
    if not args.models and args.reacher_steps <= 0 and set(args.features) != {"temporal"}:
        raise SystemExit("--reacher-steps 0 trains no goal reacher: only --features temporal learns without one "
                         "(or pass --models)")
    encoder_kwargs = {"graph": {"graph_start": args.graph_start, "rebuild_every": args.rebuild_every,
                                "n_cells": args.n_cells, "max_transitions": args.graph_transitions},
                      "temporal": {"expectile": args.expectile, "tau": args.temporal_tau,
                                   **({"gamma": args.temporal_gamma} if args.temporal_gamma else {}),
                                   **({"goal_dims": args.goal_dims} if args.goal_dims else {})}}
    rows: dict[str, dict[str, dict[str, Any]]] = {}
    for i, seed in enumerate(args.seeds):
        data = OfflineDataset.load(args.datasets[i])
        pairs = sample_pairs(data, args.pairs, args.seed)
        start = time.perf_counter()
        if args.models:
            base = SCTD3.load(args.models[i], dataset=data)
            rows.setdefault("reference model", {})[str(seed)] = distance_quality(base, data, pairs=pairs)
        elif args.reacher_steps > 0:
            base = sequential(args.env, data, "minpath", args.reacher_steps, 0, seed)
            base.learn(args.reacher_steps)
        else:  # learners without a goal reacher ("temporal") only
            base = None
        print(seed, "goal reacher", f"{time.perf_counter() - start:.0f} s", flush=True)
        for features in args.features:
            start = time.perf_counter()
            model = train_encoder(base, args.env, data, features, args.encoder_steps, seed,
                                  encoder_kwargs.get(features))
            row = {**distance_quality(model, data, pairs=pairs), "seconds": time.perf_counter() - start}
            if args.save_models:
                model.save(args.save_models / f"{features}_seed{seed}.zip")
            rows.setdefault(features, {})[str(seed)] = row
            print(seed, features, {k: round(row[k], 3) for k in MEASURES}, flush=True)
    command = "python benchmarks/studies/latent_quality.py " + shlex.join(sys.argv[1:])  # as run: no option left out
    write_json(RESULTS / f"{args.out}.json", {"command": command, "results": rows})
    lines = [f"# Latent quality on {args.env} (Spearman rho with the geodesic distance)", "", f"`{command}`", "",
             "Each learner's encoder trained alone (no USFA), on the same frozen goal reacher per seed where it "
             "uses one (`temporal` has none). latent: "
             "||varphi(s) - varphi(g)||; model: the goal reacher's Eq. (5) distance; cross-room: pairs in different "
             "rooms (four-room maze) or whose straight segment crosses a wall (PointMaze). Mean (min-max) over seeds.",
             "", "| learner | " + " | ".join(MEASURES) + " |", "|---|" + "---:|" * len(MEASURES)]
    for name, per_seed in rows.items():
        cells = []
        for key in MEASURES:
            v = np.array([r[key] for r in per_seed.values() if key in r])
            cells.append(f"{v.mean():.3f} ({v.min():.3f}-{v.max():.3f})" if len(v) else "—")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    write_text(RESULTS / f"{args.out}.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
