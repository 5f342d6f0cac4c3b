"""``sb3-sc experiment ...``: the parser and the handler that ``sb3_sc.cli`` plugs in."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from sb3_sc.cli import usage
from sb3_sc.experiments.algorithms import ALGORITHMS, PAPER_GRID, sweep
from sb3_sc.experiments.backends import BACKENDS
from sb3_sc.experiments.job import DEFAULT_FOLDERS
from sb3_sc.experiments.scores import REPS


def add_parser(sub: Any) -> None:
    """Add ``experiment zero-shot`` to the ``sb3-sc`` subcommands ``sub``."""
    p = usage.add_command(sub, "experiment", "experiment grids (zero-shot)",
                          "sb3-sc experiment zero-shot --envs SC/point_mass_maze-v0 --algos sc fb --seeds 0 1 2")
    esub = p.add_subparsers(dest="experiment", required=True)
    z = usage.add_command(esub, "zero-shot", "train and evaluate algorithms x envs x seeds zero-shot (resumable)",
                          "sb3-sc experiment zero-shot --envs walker cheetah --algos sc fb oracle --seeds 0 1 2 "
                          "--backend ray --address auto",
                          description="Jobs already finished under --out (same configuration) are skipped.")
    z.add_argument("--envs", nargs="+", required=True,
                   help="env ids or domains, e.g. SC/walker-v0 cheetah; any other Gymnasium id runs on its own reward "
                        "(or goals) at its auto preset")
    z.add_argument("--algos", nargs="+", default=list(PAPER_GRID), metavar="ALGO",
                   help=f"of {', '.join(ALGORITHMS)}, or a swept variant ALGO@KEY=VALUE (default: the paper's, "
                        f"{' '.join(PAPER_GRID)}; goal runs on the mazes only)")
    z.add_argument("--sweep", metavar="KEY:V1,V2,...", default=None,
                   help="one variant of each zero-shot algorithm per value, e.g. latent_dim:25,50,100,200 (named "
                        "sc@latent_dim=25, ...; the references run once)")
    z.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    z.add_argument("--preset", default="cpu",
                   help="cpu (zoo_configs/<algo>.yml) or paper (zoo_configs/<algo>_paper.yml)")
    z.add_argument("--hyperparams", nargs="+", metavar="KEY:VALUE",
                   help="override preset values for all algorithms; ALGO.KEY:VALUE for one (e.g. fb.z_dim:25)")
    z.add_argument("--tasks", nargs="+", default=None, help="task names to evaluate (default: all of each env)")
    z.add_argument("--episodes", type=usage.count, default=10, help="evaluation episodes per task")
    z.add_argument("--backend", default="local", choices=BACKENDS)
    z.add_argument("--jobs", type=usage.count, default=1, help="local backend: worker processes, one thread each")
    z.add_argument("--address", default=None, help="ray backend: cluster address (default: start a local Ray)")
    z.add_argument("--cpus-per-job", type=float, default=1, help="ray backend: CPUs per job (its torch threads)")
    z.add_argument("--gpus-per-job", type=float, default=0, help="ray backend: GPUs per job (fractions share one)")
    z.add_argument("--device", default="auto")
    z.add_argument("--out", type=Path, default=Path(DEFAULT_FOLDERS["out"]),
                   help="per-job results and zero_shot.{json,md,png}")
    z.add_argument("--runs", type=Path, default=Path(DEFAULT_FOLDERS["runs"]), help="per-job models and logs")
    z.add_argument("--data", type=Path, default=Path(DEFAULT_FOLDERS["data"]), help="datasets, one per env")
    z.add_argument("--reps", type=usage.count, default=REPS, help="bootstrap replications")
    z.add_argument("--report-only", action="store_true", help="run nothing; report the finished jobs")
    z.add_argument("--allow-dirty", action="store_true",
                   help="run jobs from a tree with uncommitted changes (refused otherwise: jobs record their commit)")
    z.add_argument("--mixed-data", action="store_true",
                   help="aggregate jobs of one domain trained on different datasets (refused otherwise)")
    z.add_argument("--check-reproduce", type=int, default=0, metavar="K",
                   help="rerun the first K finished jobs and report the largest return difference (0 on the same "
                        "machine, commit and data); runs nothing else")
    _add_reward_mse(esub)


def _add_reward_mse(esub: Any) -> None:
    from sb3_sc.experiments.reward_mse import FAMILIES

    r = usage.add_command(esub, "reward-mse", "best linear fit of reward families by SC, x-y and Laplacian features",
                          "sb3-sc experiment reward-mse --model runs/demo/model.zip --d 25 50 --draws 5",
                          description="Paper Section 5.2 / Figure 8 on a 2-D maze, with the Theorem 1 bound; "
                                      "writes <out>/<name>.{json,md,png}.")
    r.add_argument("--env", default="SC/point_mass_maze-v0", help="a maze env id (SC/point_mass_maze-v0, "
                   "SC/pointmaze-medium-v0, ...)")
    r.add_argument("--d", type=usage.count, nargs="+", default=[10, 25, 50, 100], help="numbers of features")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--model", type=Path, default=None, help="a trained SCTD3 zip (default: train one at --preset)")
    r.add_argument("--dataset", type=Path, default=None, help="default: the model's own dataset")
    r.add_argument("--preset", default="cpu", help="preset of the model trained without --model")
    r.add_argument("--steps", type=usage.count, default=None,
                   help="gradient steps of that model (default: the preset's)")
    r.add_argument("--hyperparams", nargs="+", metavar="KEY:VALUE", default=[],
                   help="preset values to override in that model, e.g. features:graph graph_start:1500")
    r.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES, metavar="FAMILY",
                   help=f"of {', '.join(FAMILIES)} (default: all)")
    r.add_argument("--draws", type=usage.count, default=20, help="rewards per family")
    r.add_argument("--grid", type=usage.count, default=60, help="resolution of the uniform grid of free states")
    r.add_argument("--states", type=usage.count, default=10_000, help="dataset states evaluated on")
    r.add_argument("--fit-states", type=usage.count, default=20_000, help="dataset states the K-Means are fitted on")
    r.add_argument("--laplacian-steps", type=usage.count, default=5_000,
                   help="gradient steps of each Laplacian encoder")
    r.add_argument("--device", default="cpu")
    r.add_argument("--out", type=Path, default=Path("results/reward_mse"))
    r.add_argument("--name", default="reward_mse", help="file names of the results")
    r.add_argument("--runs", type=Path, default=Path("runs/reward_mse"), help="where a model is trained")
    r.add_argument("--data", type=Path, default=Path("data/reward_mse"), help="where its dataset is collected")


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the ``experiment`` subcommand parsed by :func:`add_parser`; prints the markdown report."""
    if args.experiment == "reward-mse":
        return _run_reward_mse(args)
    from sb3_sc.experiments.grid import check_reproduce, make_jobs, run_zero_shot
    from sb3_sc.zoo import parse_hyperparams

    usage.tasks([usage.env_id(env, domains=True) for env in args.envs], args.tasks,
                "its one task is its own reward (or goals)")
    with usage.input_errors():  # presets, overrides and the grid resolve before any job runs
        overrides = parse_hyperparams(args.hyperparams)
        if args.sweep:
            args.algos = sweep(args.algos, args.sweep)
        make_jobs(args.envs, args.algos, args.seeds, args.preset, overrides, args.tasks, args.episodes)
    if args.check_reproduce:
        with usage.input_errors():
            checked = check_reproduce(args.envs, args.algos, args.seeds, args.check_reproduce, args.preset, args.out,
                                      args.data, overrides, args.tasks, args.episodes, args.device)
        for row in checked["jobs"]:
            data = "" if row["dataset_matches"] else " (its dataset differs from the one it trained on)"
            print(f"{row['job']}: largest return difference {row['max_abs_difference']:g}{data}")
        print(f"largest over {len(checked['jobs'])} jobs: {checked['max_abs_difference']:g} "
              f"(written to {args.out / 'reproduce.json'})")
        return checked
    with usage.input_errors():  # a dirty tree or mixed datasets: refused before any job runs
        report = run_zero_shot(args.envs, args.algos, args.seeds, preset=args.preset, out=args.out, runs=args.runs,
                               data=args.data, overrides=overrides, tasks=args.tasks,
                               episodes=args.episodes, backend=args.backend, jobs=args.jobs, address=args.address,
                               cpus_per_job=args.cpus_per_job, gpus_per_job=args.gpus_per_job, device=args.device,
                               reps=args.reps, report_only=args.report_only, allow_dirty=args.allow_dirty,
                               mixed_data=args.mixed_data)
    print((args.out / "zero_shot.md").read_text())
    return report


def _run_reward_mse(args: argparse.Namespace) -> dict[str, Any]:
    from sb3_sc.experiments.reward_mse import reward_mse, study_model, write_results
    from sb3_sc.zoo import parse_hyperparams

    usage.benchmark_id(args.env)
    if args.model and args.hyperparams:
        raise usage.UsageError("--hyperparams configures the model trained without --model; drop one of them")
    if args.model and not Path(args.model).is_file():
        raise usage.UsageError(f"{args.model}: no such model file")
    with usage.input_errors():  # a wrong preset, override, dataset or model names itself
        overrides = parse_hyperparams(args.hyperparams)
        model, dataset, source = study_model(args.env, args.model, args.dataset, preset=args.preset,
                                             steps=args.steps, seed=args.seed, runs=args.runs, data=args.data,
                                             device=args.device, overrides=overrides)
    result = reward_mse(model, dataset, args.d, args.families, draws=args.draws, grid=args.grid, states=args.states,
                        fit_states=args.fit_states, laplacian_steps=args.laplacian_steps, seed=args.seed)
    result["model"] = source
    parts = ["sb3-sc experiment reward-mse", f"--env {args.env}", "--d " + " ".join(map(str, args.d)),
             f"--seed {args.seed}", f"--model {args.model}" if args.model else f"--preset {args.preset}"]
    parts += [f"--{k} {v}" for k, v in (("steps", args.steps), ("dataset", args.dataset)) if v is not None]
    if args.hyperparams:
        parts.append("--hyperparams " + " ".join(f"'{h}'" for h in args.hyperparams))
    parts += [f"--draws {args.draws} --grid {args.grid} --states {args.states} --fit-states {args.fit_states}",
              f"--laplacian-steps {args.laplacian_steps} --families " + " ".join(args.families)]
    md = write_results(result, args.out, " ".join(parts), args.name)
    print(md.read_text())
    return result
