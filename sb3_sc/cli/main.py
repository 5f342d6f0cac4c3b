"""The ``sb3-sc`` command (also ``python -m sb3_sc``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import sc_envs
from sb3_sc.cli import experiment as experiments_cli
from sb3_sc.cli import usage
from sb3_sc.cli.usage import UsageError, add_command
from sb3_sc.common.datasets import DatasetError, OfflineDataset
from sb3_sc.common.envs import EnvError
from sb3_sc.viz.overview import FIGURES, write_report
from sb3_sc.viz.plane import EMBEDDINGS

if TYPE_CHECKING:
    from sb3_sc.sctd3 import SCTD3

DESCRIPTION = ("Successor Clusters for zero-shot RL: collect a reward-free dataset, train on it,\n"
               "evaluate zero-shot on any task, look inside the model. Also python -m sb3_sc.")
DEMO_PLAN_TASKS = ("goal_07", "goal_19")  # the adjacent room, the far room's far corner
# mistakes in the input: one line on stderr and exit status 2, not a traceback
USER_ERRORS = (UsageError, DatasetError, EnvError, FileExistsError)
COMMAND_KEYS = {"seed", "device", "verbose", "policy"}  # SCTD3 arguments that `train` sets, not --hyperparams


def _collect(args: argparse.Namespace) -> OfflineDataset:
    if args.out.exists() and not args.overwrite:  # before the collection, not after it
        raise UsageError(f"{args.out} already exists (pass --overwrite to replace it)")
    options = usage.env_options(args)  # --import first: it may register the id
    env = usage.make(usage.env_id(args.env), **options)
    try:
        with usage.input_errors():
            data = OfflineDataset.collect(env, args.steps, policy=args.policy, seed=args.seed, reset=args.reset)
    finally:
        env.close()
    data.save(args.out, overwrite=args.overwrite)
    print(f"wrote {data} to {args.out}")
    return data


def _dataset(args: argparse.Namespace) -> None:
    with usage.input_errors():  # an unknown --domain
        data = OfflineDataset.load(args.path, domain=args.domain, progress_bar=True)
    _info(data, args.heatmap or args.path / "coverage.png")


def _info(data: OfflineDataset, heatmap: Path | None) -> None:
    print(json.dumps(data.summary(), indent=2))
    if heatmap is not None and data.domain is not None and sc_envs.geometry(data.domain) is not None:
        from sb3_sc.viz import plot_coverage

        print(f"coverage heatmap: {plot_coverage(data, heatmap)}")


def _train(args: argparse.Namespace) -> SCTD3:
    from sb3_sc import pipeline
    from sb3_sc.sctd3 import SCTD3
    from sb3_sc.zoo import RUN_KEYS, parse_hyperparams, with_overrides

    options = usage.env_options(args)  # --import first: it may register the id
    env_id = usage.env_id(args.env)
    made = usage.make(env_id, **options)
    with usage.input_errors():
        overrides = parse_hyperparams(args.hyperparams)
        taken = sorted(set(overrides) & COMMAND_KEYS)
        if taken:
            raise usage.UsageError(f"--hyperparams {', '.join(taken)}: the command sets it (--seed, --device), not "
                                   "a preset")
        data = pipeline.existing_dataset(args.dataset)  # else collected below, once the preset is known
        size = len(data) if data is not None else (overrides.get("dataset") or {}).get("steps")
        preset = with_overrides(pipeline.preset_args(env_id, args.preset, made, size), overrides)
        SCTD3.check_options(**{key: value for key, value in preset.items() if key not in RUN_KEYS})  # before any work
        if data is None:
            data = pipeline.dataset_for(env_id, preset, args.dataset, args.seed, **options)
    usage.dataset_matches(data, env_id, made)
    made.close()
    model = pipeline.train(env_id, data, args.out, preset=args.preset, steps=args.steps, seed=args.seed,
                           device=args.device, **options, **{k: v for k, v in overrides.items() if k != "dataset"})
    print(f"wrote {args.out / 'model.zip'} (arguments: {args.out / 'preset.yml'})")
    if args.evaluate:
        _report(model, env_id, args, options)
    return model


def _evaluate(args: argparse.Namespace) -> None:
    options = usage.env_options(args)  # --import first: it may register the id
    env_id = usage.env_id(args.env)
    usage.tasks([env_id], args.tasks, "pass --reward MODULE:FUNCTION, or nothing for the env's own reward")
    made = usage.make(env_id, **options)
    data = OfflineDataset.load(args.dataset) if args.dataset else None
    model = usage.load_model(args.model, env_id, dataset=data, device=args.device, made=made)
    made.close()
    _report(model, env_id, args, options)


def _report(model: SCTD3, env_id: str, args: argparse.Namespace, options: dict[str, Any]) -> None:
    """Evaluate zero-shot and print the report: named tasks on sb3-sc's envs, else ``--reward`` or the env's own."""
    from sb3_sc import pipeline
    from sb3_sc.planning import HierarchicalSC

    out = args.out
    reward = getattr(args, "reward", None)
    if usage.is_benchmark(env_id) and reward is None:
        pipeline.evaluate(model, env_id, out, tasks=getattr(args, "tasks", None), n_episodes=args.episodes,
                          seed=args.seed)
    else:
        agents = {"planning agent": HierarchicalSC(model, seed=args.seed)} if HierarchicalSC.supports(model) else {}
        with usage.input_errors():  # a reward function that fails or returns the wrong shape
            pipeline.evaluate_env(model, env_id, out, reward_of=usage.reward_function(reward) if reward else None,
                                  reward_name=reward, n_episodes=args.episodes, seed=args.seed, agents=agents,
                                  **options)
    print((out / "report.md").read_text())


def _demo(args: argparse.Namespace) -> None:
    """Collect the maze dataset, train SCTD3 (cpu preset), evaluate zero-shot on all 24 maze tasks: the
    plain SC policy beside the planning agent (HierarchicalSC, plan mode)."""
    from sb3_sc import pipeline
    from sb3_sc.planning import HierarchicalSC
    from sb3_sc.viz import plot_maze_model, plot_plan_modes

    out = Path(args.out)
    env = "SC/point_mass_maze-v0"
    usage.tasks([env], args.tasks)
    train = argparse.Namespace(env=env, preset="cpu", dataset=out / "dataset", out=out, steps=args.train_steps,
                               seed=args.seed, device="auto", hyperparams=None, evaluate=False,
                               episodes=args.episodes, env_kwargs=None, imports=[], obs_keys=None)
    model = _train(train)
    agent = HierarchicalSC(model, seed=args.seed)
    print(f"planning agent: {agent.save(out / 'planner.zip')} ({agent.cell_graph}, {agent.cluster_graph})")
    pipeline.evaluate(model, env, out, tasks=args.tasks, n_episodes=args.episodes, seed=args.seed,
                        agents={"planning agent": agent})
    print((out / "report.md").read_text())
    _info(OfflineDataset.load(out / "dataset"), out / "coverage.png")
    print(f"clusters and distances: {plot_maze_model(model, out / 'maze_model.png')}")
    for task in (t for t in DEMO_PLAN_TASKS if args.tasks is None or t in args.tasks):
        print(f"{task}, every mode: {plot_plan_modes(agent, env, task, out / f'plans_{task}.png', seed=args.seed)}")
    print(f"figures and their page: {write_report(model, out / 'viz', task=DEMO_PLAN_TASKS[0], agent=agent).page}")


def _viz(args: argparse.Namespace) -> None:
    data = OfflineDataset.load(args.dataset) if args.dataset else None
    model = usage.load_model(args.model, _env_of(data), dataset=data, device=args.device)
    env = _env_of(model.dataset)
    if args.task is not None and env is not None:
        usage.tasks([env], [args.task])
    compare = [usage.load_model(path, env, dataset=data, device=args.device) for path in args.compare]  # its env too
    report = write_report(model, args.out, what=args.what, task=args.task, compare=compare,
                          episode_steps=args.episode_steps, resolution=args.resolution, frames=args.frames,
                          embedding=args.embedding, seed=args.seed)
    for name, why in report.skipped.items():
        print(f"skipped {name}: {why}")
    print(f"wrote {len(report.figures)} figures and {report.page}")


def _env_of(data: OfflineDataset | None) -> str | None:
    """The env id a dataset was collected on (None: unknown, or no dataset)."""
    if data is None:
        return None
    return sc_envs.env_id(data.domain) if data.domain is not None else data.env_id


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sb3-sc", description=DESCRIPTION, epilog="example:\n  sb3-sc demo --seed 0",
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error in the input")
    sub = parser.add_subparsers(dest="command", required=True)

    p = add_command(sub, "collect", "collect a reward-free dataset (ExORL layout)",
                    "sb3-sc collect --env SC/point_mass_maze-v0 --steps 200000 --policy ou --seed 0 --out data/maze")
    usage.add_env_arguments(p)
    p.add_argument("--steps", type=usage.count, required=True, help="number of transitions")
    p.add_argument("--policy", default="random", choices=["random", "ou", "rnd"],
                   help="rnd: URLB's RND exploration agent, learning while it collects (maze: from the URLB start)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reset", default=None, choices=["urlb", "uniform"],
                   help="sb3-sc's mazes: the start (default uniform for random/ou: random play never leaves the "
                        "URLB start room; urlb for rnd); other envs reset as they do")
    p.add_argument("--out", required=True, type=Path, help="dataset folder to write")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out folder")

    p = add_command(sub, "dataset", "inspect a dataset", "sb3-sc dataset info data/maze")
    dsub = p.add_subparsers(dest="dataset_command", required=True)
    info = add_command(dsub, "info", "size, episodes, ranges; mazes: coverage and a heatmap PNG",
                       "sb3-sc dataset info datasets/walker/rnd --domain walker")
    info.add_argument("path", type=Path)
    info.add_argument("--domain", default=None, help="domain of a folder without meta.json (real ExORL data)")
    info.add_argument("--heatmap", type=Path, default=None, help="PNG path (default: <path>/coverage.png)")

    p = add_command(sub, "train", "train SCTD3 offline from a zoo_configs preset",
                    "sb3-sc train --env SC/point_mass_maze-v0 --preset cpu --dataset data/maze --out runs/maze "
                    "--seed 0 --evaluate")
    usage.add_env_arguments(p)
    p.add_argument("--preset", default=None,
                   help="cpu (zoo_configs/sctd3.yml), paper (zoo_configs/sctd3_paper.yml) or auto (sized for the "
                        "env and the data; written to OUT/preset.yml); default: cpu where the env has one, else auto")
    p.add_argument("--dataset", type=Path, required=True, help="dataset folder (collected there if missing)")
    p.add_argument("--out", type=Path, required=True, help="run folder: model.zip, progress.csv, curves")
    p.add_argument("--steps", type=usage.count, default=None, help="gradient steps (default: the preset's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--hyperparams", nargs="+", metavar="KEY:VALUE",
                   help="override preset values, e.g. batch_size:512 'goal_reacher_kwargs:{n_step: 5}'")
    p.add_argument("--evaluate", action="store_true",
                   help="then evaluate zero-shot: all tasks, or the env's own reward")
    p.add_argument("--episodes", type=usage.count, default=10)

    p = add_command(sub, "evaluate", "zero-shot evaluation of a trained SCTD3",
                    "sb3-sc evaluate --model runs/maze/model.zip --env SC/point_mass_maze-v0 --tasks goal_07 "
                    "--out runs/maze/eval")
    p.add_argument("--model", type=Path, required=True)
    usage.add_env_arguments(p)
    p.add_argument("--dataset", type=Path, default=None, help="dataset (default: the one the model saved)")
    p.add_argument("--tasks", nargs="*", default=None, help="task names of sb3-sc's envs (default: all)")
    p.add_argument("--reward", default=None, metavar="MODULE:FUNCTION",
                   help="reward function of next observations (N, obs_dim) -> (N,), importable from the current "
                        "folder (default: named tasks on SC/* envs, else the env's own reward: a goal env's goals)")
    p.add_argument("--episodes", type=usage.count, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--out", type=Path, required=True, help="folder for report.md / report.json")

    p = add_command(sub, "demo", "the main job end to end on a small default (the maze)",
                    "sb3-sc demo --seed 1 --out runs/demo1")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--train-steps", type=usage.count, default=None, help="gradient steps (default: the cpu preset's)")
    p.add_argument("--episodes", type=usage.count, default=10, help="episodes per task (URLB: 10)")
    p.add_argument("--tasks", nargs="*", default=None, help="task names (default: all 24)")
    p.add_argument("--out", type=Path, default=Path("runs/demo"))

    p = add_command(sub, "viz", "the paper's Section 5.3 figures of a trained SCTD3, and DIR/index.html",
                    "sb3-sc viz --model runs/demo/model.zip --out runs/demo/viz --what reward occupancy")
    p.add_argument("--model", type=Path, required=True)
    p.add_argument("--dataset", type=Path, default=None, help="dataset (default: the one the model saved)")
    p.add_argument("--out", type=Path, required=True, help="folder for the figures and index.html")
    p.add_argument("--what", nargs="+", default=list(FIGURES), choices=FIGURES, help="figures (default: all)")
    p.add_argument("--task", default=None, help="task of Figure 11 and the planner (default: the domain's last)")
    p.add_argument("--compare", nargs="*", type=Path, default=[], help="more models whose latents Figure 10 shows")
    p.add_argument("--episode-steps", type=usage.count, default=None, help="cut zero-shot episodes (default: full)")
    p.add_argument("--resolution", type=usage.count, default=40, help="maze cells per side")
    p.add_argument("--frames", type=usage.count, default=40, help="steps the occupancy GIF shows")
    p.add_argument("--embedding", default="tsne", choices=EMBEDDINGS, help="2-D embedding of latents")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")

    experiments_cli.add_parser(sub)
    return parser


COMMANDS: dict[str, Callable[[argparse.Namespace], Any]] = {
    "collect": _collect, "dataset": _dataset, "train": _train, "evaluate": _evaluate, "demo": _demo,
    "experiment": experiments_cli.run, "viz": _viz,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``sb3-sc``; a mistake in the input (:data:`USER_ERRORS`) prints one line on stderr and returns
    2 (``--debug``: raises it, traceback and all)."""
    args = build_parser().parse_args(argv)
    try:
        COMMANDS[args.command](args)
    except USER_ERRORS as e:
        if args.debug:
            raise
        print(f"sb3-sc {args.command}: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
