"""Zero-shot on a goal env with no reward code: gymnasium-robotics PointMaze, its own goals and reward.

The env draws a new goal at every reset; ``ZeroShotWrapper`` infers each episode's task from that
goal (the env's ``compute_reward`` on the achieved goals the dataset stored), for the plain SC policy
and for the planning agent alike, and SB3's tools evaluate either.

Run: ``python examples/goal_env.py --seed 0`` (``--tiny``: a seconds-long smoke run).
"""

from __future__ import annotations

import argparse

from sb3_sc import SCTD3, HierarchicalSC, OfflineDataset, make_env
from sb3_sc.evaluation import evaluate_on_env
from sb3_sc.zoo import auto_preset

ENV_ID = "PointMaze_UMaze-v3"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tiny", action="store_true", help="tiny data, networks and training (for the tests)")
    args = parser.parse_args()

    env = make_env(ENV_ID)  # the Dict observation flattened, the achieved goal kept for relabelling
    data = OfflineDataset.collect(env, 2_000 if args.tiny else 200_000, seed=args.seed, progress_bar=not args.tiny)
    preset = auto_preset(env, len(data))  # the sizes `sb3-sc train --preset auto` picks; see preset.yml there
    steps, _ = preset.pop("n_timesteps"), preset.pop("dataset")
    if args.tiny:
        steps, preset["policy_kwargs"] = 50, {"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}
    model = SCTD3("MlpPolicy", env, dataset=data, seed=args.seed, **preset)
    model.learn(steps, progress_bar=not args.tiny)

    agents = {"SC policy": model, "planning agent": HierarchicalSC(model, seed=args.seed), "random": None}
    for name, agent in agents.items():
        result = evaluate_on_env(agent, lambda: make_env(ENV_ID), n_episodes=2 if args.tiny else 20, seed=args.seed)
        print(f"{name}: success {100 * result['success']:.0f}% of episodes, return {result['return']:.1f}")


if __name__ == "__main__":
    main()
