"""rl_zoo3's own ``train`` and ``enjoy`` for sb3_sc's algorithms: ``python -m sb3_sc.zoo train|enjoy ...``.

:func:`register` adds SCTD3, FBTD3 and GoalTD3 to rl_zoo3 (its ``ALGOS``, its samplers, its
experiment manager), then rl_zoo3's commands run unchanged::

    python -m sb3_sc.zoo train --algo sctd3 --env SC/point_mass_maze-v0 -conf zoo_configs/sctd3.yml
    python -m sb3_sc.zoo enjoy --algo sctd3 --env SC/point_mass_maze-v0 -f logs --env-kwargs "task:'goal_07'"

Offline algorithms take no env steps: ``n_timesteps`` counts gradient steps, the zoo's
``model.learn(n_timesteps)`` runs that many, and ``--eval-freq``, ``--save-freq`` and
``--n-evaluations`` count gradient steps too. The env gives the spaces and the evaluation
episodes. The ``dataset`` hyperparameter is the data: a folder, or ``{steps, policy}``, collected
on first use. Evaluations (``--eval-freq``) and the ``-optimize`` objective are zero-shot: the mean
return over the env's tasks, or over those of ``--eval-env-kwargs task:...``, each task inferred
from the model's dataset (Eq. 10).
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import optuna
import rl_zoo3.enjoy
import rl_zoo3.exp_manager
import rl_zoo3.hyperparams_opt
import rl_zoo3.train
import rl_zoo3.utils
import yaml
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import get_callback_list
from stable_baselines3.common.callbacks import BaseCallback

import sc_envs
from sb3_sc import pipeline
from sb3_sc.common.datasets import OfflineDataset
from sb3_sc.common.envs import GoalObservation, env_has_goals, import_modules, is_benchmark, make_env, resolve_env_id
from sb3_sc.common.io import atomic_path
from sb3_sc.common.protocols import ZeroShotModel
from sb3_sc.evaluation import evaluate_on_env, evaluate_zero_shot, infer_from_dataset
from sb3_sc.experiments.grid import DATASET_SEED, dataset_folder
from sb3_sc.fb import FBTD3
from sb3_sc.goal import GoalTD3
from sb3_sc.sctd3 import SCTD3
from sb3_sc.zoo import ORACLE_KEYS, auto_preset, hyperparams_opt, preset_file

ALGOS: dict[str, type[SCTD3 | FBTD3 | GoalTD3]] = {"sctd3": SCTD3, "fbtd3": FBTD3, "goaltd3": GoalTD3}
DATA_ROOT = Path("data/zero_shot")  # datasets collected from a spec: the experiment runner's folder, shared with it
COMMANDS = {"train": rl_zoo3.train.train, "enjoy": rl_zoo3.enjoy.enjoy}
USAGE = ("usage: python -m sb3_sc.zoo {train,enjoy} [rl_zoo3 arguments], e.g.\n"
         "  python -m sb3_sc.zoo train --algo sctd3 --env SC/point_mass_maze-v0 -conf zoo_configs/sctd3.yml\n"
         "  python -m sb3_sc.zoo enjoy --algo sctd3 --env SC/point_mass_maze-v0 -f logs --no-render \\\n"
         "      --env-kwargs \"task:'goal_07'\"")


class MeanZeroShotEvalCallback(BaseCallback):
    """Every ``eval_freq`` gradient steps, the mean zero-shot return over ``tasks``
    (:func:`~sb3_sc.evaluation.evaluate_zero_shot`, each task inferred from the model's dataset).

    Logged as ``eval/zero_shot_return``; the best model saved as ``<best_model_save_path>/best_model.zip``
    (rl_zoo3's ``--load-best``); every evaluation written to ``<log_path>/evaluations.npz`` (``timesteps``,
    ``results``: one mean return per task, ``tasks``). With an Optuna ``trial``, each evaluation is
    reported to it, and a pruned trial stops training with ``is_pruned`` set.
    """

    def __init__(self, env_id: str, tasks: Sequence[str], eval_freq: int, n_episodes: int = 5, seed: int = 0,
                 trial: optuna.Trial | None = None, best_model_save_path: str | None = None,
                 log_path: str | None = None, verbose: int = 1) -> None:
        super().__init__(verbose)
        if eval_freq < 1:
            raise ValueError(f"eval_freq must be >= 1 gradient step, got {eval_freq}")
        self.env_id, self.tasks, self.eval_freq = env_id, list(tasks), eval_freq
        self.n_episodes, self.seed, self.trial = n_episodes, seed, trial
        self.best_model_save_path, self.log_path = best_model_save_path, log_path
        self.last_mean_return = self.best_mean_return = -np.inf
        self.is_pruned = False
        self.timesteps: list[int] = []
        self.results: list[list[float]] = []

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq:
            return True
        if self.tasks:
            results = evaluate_zero_shot(cast(ZeroShotModel, self.model), self.env_id, self.tasks,
                                         n_episodes=self.n_episodes, seed=self.seed)
            returns = [results[task]["return"] for task in self.tasks]
        else:  # an env of its own reward (or its own goals)
            returns = [evaluate_on_env(self.model, lambda: make_env(self.env_id), n_episodes=self.n_episodes,
                                       seed=self.seed)["return"]]
        self.last_mean_return = float(np.mean(returns))
        self.timesteps.append(self.num_timesteps)
        self.results.append(returns)
        self.logger.record("eval/zero_shot_return", self.last_mean_return)
        self.logger.dump(self.num_timesteps)  # as SB3's EvalCallback: the evaluation is its own row
        if self.verbose:
            what = (f"over {len(self.tasks)} task{'s' * (len(self.tasks) > 1)}" if self.tasks
                    else "on the env's own reward")
            print(f"Eval num_timesteps={self.num_timesteps}, mean zero-shot return {what}: {self.last_mean_return:.2f}")
        if self.log_path is not None:
            with atomic_path(Path(self.log_path) / "evaluations.npz") as tmp:
                np.savez(tmp, timesteps=np.array(self.timesteps), results=np.array(self.results),
                         tasks=np.array(self.tasks or ["own reward"]))
        if self.last_mean_return > self.best_mean_return:
            self.best_mean_return = self.last_mean_return
            if self.best_model_save_path is not None:
                self.model.save(Path(self.best_model_save_path) / "best_model.zip")
        if self.trial is not None:
            self.trial.report(self.last_mean_return, len(self.timesteps))
            if self.trial.should_prune():
                self.is_pruned = True
                return False
        return True


class OfflineExperimentManager(ExperimentManager):
    """rl_zoo3's ``ExperimentManager``; for sb3_sc's algorithms (others pass through unchanged): the
    presets of ``zoo_configs/<algo>.yml`` when no ``-conf`` is given, the ``dataset`` hyperparameter
    made data, and zero-shot evaluation (``--eval-freq``) and objective (``-optimize``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.offline = self.algo in ALGOS
        if self.offline and kwargs.get("config") is None:
            self.config = str(preset_file(self.algo))

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """rl_zoo3's, but SCTD3 on an env that the config file does not name gets :func:`~sb3_sc.zoo.auto_preset`
        (a Dict observation flattened by ``GoalObservation`` through rl_zoo3's ``env_wrapper``)."""
        if self.algo != "sctd3" or not self.config.endswith((".yml", ".yaml")):
            return super().read_hyperparameters()
        config = yaml.safe_load(Path(self.config).read_text()) or {}
        env_id = self.env_name.gym_id
        if env_id in config or "default" in config:
            return super().read_hyperparameters()
        env = make_env(env_id)
        auto = {"policy": "MlpPolicy", **auto_preset(env)}
        if isinstance(env, GoalObservation):
            auto["env_wrapper"] = "sb3_sc.common.envs.GoalObservation"
        env.close()
        print(f"{env_id} has no entry in {self.config}: SCTD3 at preset auto (sb3_sc.zoo.auto_preset)")
        generated = Path(self.log_folder) / "auto_presets" / f"{env_id.replace('/', '-')}.yml"
        generated.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(generated) as tmp:
            tmp.write_text(yaml.safe_dump({**config, env_id: auto}, sort_keys=False))
        self.config = str(generated)
        return super().read_hyperparameters()

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]) -> tuple[dict[str, Any], Any, Any, Any]:
        hyperparams, env_wrapper, callbacks, vec_env_wrapper = super()._preprocess_hyperparams(hyperparams)
        if self.offline and "dataset" in hyperparams:
            hyperparams["dataset"] = self._dataset(hyperparams["dataset"])
        if self.offline:
            for key in ORACLE_KEYS:  # the grid's oracle reads them (sb3_sc.experiments), not the agent
                hyperparams.pop(key, None)
        return hyperparams, env_wrapper, callbacks, vec_env_wrapper

    def _dataset(self, spec: Any) -> OfflineDataset | None:
        """The ``dataset`` hyperparameter as data: a folder is loaded; ``{steps, policy}`` (optional ``seed``,
        default 0) is collected once into ``data/zero_shot/``, where later runs find it; null learns online."""
        env_id = self.env_name.gym_id
        if spec is None:
            return None
        if isinstance(spec, str | Path):
            return OfflineDataset.load(Path(spec).resolve())
        if isinstance(spec, dict) and {"steps", "policy"} <= spec.keys():
            spec = {**spec, "seed": spec.get("seed", DATASET_SEED)}
            return pipeline.dataset_for(env_id, {"dataset": spec}, dataset_folder(DATA_ROOT, env_id, spec).resolve(),
                                          spec["seed"])
        raise ValueError(f"dataset hyperparameter {spec!r}: expected a dataset folder, {{steps: N, policy: "
                         "random|ou|rnd}} or null (online)")

    def _eval_tasks(self) -> list[str]:
        """The tasks of the zero-shot evaluations: ``--eval-env-kwargs task:`` (a name or a list), else the env's
        (none for an env that is not sb3-sc's: it is evaluated on its own reward)."""
        task = self.eval_env_kwargs.get("task")
        if task is None and not is_benchmark(self.env_name.gym_id):
            return []  # the env's own reward
        if task is None:
            return list(sc_envs.tasks(sc_envs.domain_of(self.env_name.gym_id)))
        return [task] if isinstance(task, str) else list(task)

    def create_callbacks(self) -> None:
        if not self.offline:
            return super().create_callbacks()
        # rl_zoo3's EvalCallback would run evaluate_policy on the reward-free env: ours instead
        eval_freq, self.eval_freq = self.eval_freq, -1
        super().create_callbacks()
        self.eval_freq = eval_freq
        if eval_freq > 0 and not self.optimize_hyperparameters:
            self.callbacks.append(MeanZeroShotEvalCallback(
                self.env_name.gym_id, self._eval_tasks(), eval_freq, n_episodes=self.n_eval_episodes, seed=self.seed,
                best_model_save_path=self.save_path, log_path=self.save_path, verbose=self.verbose))

    def hyperparameters_optimization(self) -> None:
        if self.offline and self.algo not in rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER:
            raise ValueError(f"-optimize has no sampler for {self.algo}; samplers: "
                             f"{', '.join(hyperparams_opt.HYPERPARAMS_SAMPLER)}")
        super().hyperparameters_optimization()

    def objective(self, trial: optuna.Trial) -> float:
        """rl_zoo3's objective for its own algorithms; for ours, the mean zero-shot return over the eval tasks
        after ``n_timesteps`` gradient steps, evaluated ``n_evaluations`` times on the way (for the pruner)."""
        if not self.offline:
            return super().objective(trial)
        sampled = rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo](trial, self.n_actions, 1, {})
        kwargs = {**self._hyperparams, **sampled}
        model = ALGOS[self.algo](env=self.create_envs(1, no_log=True), seed=self.seed + trial.number,
                                 verbose=self.verbose if self.verbose >= 2 else 0, device=self.device, **kwargs)
        evaluation = MeanZeroShotEvalCallback(self.env_name.gym_id, self._eval_tasks(),
                                              max(self.n_timesteps // self.n_evaluations, 1),
                                              n_episodes=self.n_eval_episodes, seed=self.seed, trial=trial, verbose=0)
        try:
            model.learn(self.n_timesteps, callback=[*get_callback_list({"callback": self.specified_callbacks}),
                                                    evaluation])
        except (AssertionError, ValueError, FloatingPointError) as error:  # as rl_zoo3: diverging settings are pruned
            raise optuna.TrialPruned(f"{type(error).__name__}: {error}") from error
        finally:
            assert model.env is not None
            model.env.close()
        if evaluation.is_pruned:
            raise optuna.TrialPruned()
        return evaluation.last_mean_return


RECORDED_REWARD = "recorded reward"  # enjoy's task on an env sb3-sc has no tasks for: what its dataset recorded


class ZeroShotLoader:
    """What rl_zoo3's ``enjoy`` calls as ``ALGOS[algo].load``: the model, set on ``task`` (its task vector,
    or goal, inferred from ``n_reward_samples`` of the model's dataset relabelled for ``task``, Eq. 10;
    :data:`RECORDED_REWARD`: the rewards the env returned while the dataset was collected)."""

    def __init__(self, algo_class: type[SCTD3 | FBTD3 | GoalTD3], task: str, n_reward_samples: int = 10_000) -> None:
        self.algo_class, self.task, self.n_reward_samples = algo_class, task, n_reward_samples
        self.__name__ = algo_class.__name__

    def load(self, path: str, **kwargs: Any) -> SCTD3 | FBTD3 | GoalTD3:
        model = self.algo_class.load(path, **kwargs)
        task = None if self.task == RECORDED_REWARD else self.task
        model.set_task(infer_from_dataset(model, task, self.n_reward_samples, seed=kwargs.get("seed") or 0))
        data = model.dataset
        assert data is not None  # infer_from_dataset() above raised without one
        n = min(self.n_reward_samples, len(data))
        what = "the reward its dataset recorded" if task is None else f"task {task!r}"
        print(f"Zero-shot on {what}, inferred from {n} transitions of {data}")
        return model


def register(task: str | None = None) -> None:
    """Add sb3_sc's algorithms to rl_zoo3 wherever it looks them up: its ``ALGOS`` (one dict that
    ``rl_zoo3.utils`` defines and train, enjoy, the experiment manager and the other scripts import:
    updated in place, so every module sees them), its ``HYPERPARAMS_SAMPLER`` and
    ``HYPERPARAMS_CONVERTER`` (likewise), and ``train``'s experiment manager
    (:class:`OfflineExperimentManager`, which leaves rl_zoo3's own algorithms as they were). Idempotent.

    :param task: for ``enjoy``: the loaded models act zero-shot on this task (:class:`ZeroShotLoader`)
    """
    entries = {name: cls if task is None else ZeroShotLoader(cls, task) for name, cls in ALGOS.items()}
    tables = {id(t): t for name, module in list(sys.modules.items()) if name.split(".")[0] == "rl_zoo3"
              and isinstance(t := getattr(module, "ALGOS", None), dict)}
    for table in tables.values():
        table.update(entries)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER.update(hyperparams_opt.HYPERPARAMS_SAMPLER)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER.update(hyperparams_opt.HYPERPARAMS_CONVERTER)
    rl_zoo3.train.ExperimentManager = OfflineExperimentManager  # type: ignore[misc]


def enjoy_task(argv: Sequence[str]) -> str | None:
    """The task of ``enjoy``'s ``--env-kwargs task:'<name>'`` for one of our algorithms (None for rl_zoo3's own).
    On an env that is not sb3-sc's: :data:`RECORDED_REWARD`, the reward the env returned during collection.

    :raises ValueError: for our algorithms without a task, or with a task that rl_zoo3 cannot read
        (it evaluates each value as Python: the name needs quotes); a goal env (a new goal every episode:
        ``sb3-sc evaluate`` infers each one)
    """
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo")
    parser.add_argument("--env")
    parser.add_argument("--env-kwargs", nargs="+", default=[])
    args, _ = parser.parse_known_args(argv)
    if args.algo not in ALGOS:
        return None
    values = [item.partition(":")[2] for item in args.env_kwargs if item.startswith("task:")]
    if args.env is not None and not is_benchmark(resolve_env_id(args.env)):
        if values:
            raise ValueError(f"{args.env} has no named tasks: leave out --env-kwargs task: (enjoy acts on the "
                             "reward its dataset recorded)")
        if env_has_goals(args.env):
            raise ValueError(f"{args.env} draws a new goal every episode and enjoy acts on one task: run "
                             f"`sb3-sc evaluate --env {args.env} --model MODEL.zip`, which infers each episode's")
        return RECORDED_REWARD
    example = "--env-kwargs \"task:'goal_07'\""
    if not values:
        raise ValueError(f"enjoy shows a zero-shot {args.algo} agent on one task: name it, e.g. {example}")
    try:
        task = ast.literal_eval(values[-1])
    except (ValueError, SyntaxError):
        task = None
    if not isinstance(task, str):
        raise ValueError(f"--env-kwargs task:{values[-1]}: rl_zoo3 reads values as Python, quote the name: {example}")
    return task


def _env_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--env")
    parser.add_argument("--gym-packages", nargs="+", default=[])  # rl_zoo3's: modules that register envs
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m sb3_sc.zoo train|enjoy [rl_zoo3 arguments]``: rl_zoo3's command with our algorithms registered."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] not in COMMANDS:
        print(USAGE, file=sys.stderr)
        return 2
    command, rest = args[0], args[1:]
    try:
        env_arg, _ = _env_parser().parse_known_args(rest)
        import_modules(env_arg.gym_packages)  # before the id is looked up: they may register it
        if env_arg.env is not None:  # gymnasium-robotics ids register here; an unknown id fails in one line
            resolve_env_id(env_arg.env, import_option="--gym-packages")
        task = enjoy_task(rest) if command == "enjoy" else None
    except ValueError as error:
        print(f"python -m sb3_sc.zoo {command}: {error}", file=sys.stderr)
        return 2
    register(task)
    saved, sys.argv = sys.argv, [f"python -m sb3_sc.zoo {command}", *rest]  # rl_zoo3 parses sys.argv
    try:
        COMMANDS[command]()
    finally:
        sys.argv = saved
        if task is not None:  # the classes again, for what this process runs next
            register()
    return 0
