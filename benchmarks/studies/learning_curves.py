"""Learning curves past the cpu budget: zero-shot quality against gradient steps, resumable.

Question: does our SC keep improving with more gradient steps than the cpu preset's 20-40k, or does it
plateau, and where does it stand beside FB and the oracle (SB3 TD3 on the true reward) trained for as
many steps on the same data?

A *run* is one curve, one seed: an agent trained offline on the env's dataset of the zero-shot grid (the
cpu preset's collection, seed 0, so the curves and the grid share data) and evaluated every
``eval_every`` gradient steps as the grid evaluates it (10 episodes per task from the standard start,
task vectors inferred from 10,000 relabelled transitions). Runs:

- ``maze-sc``: SC (cpu preset) on the four-room maze, to 300k steps; success on the 20 evaluation goals
  of the plain SC policy and of the planning agent in its ``switch`` and ``plan`` modes.
- ``walker-sc``, ``walker-fb``, ``walker-oracle``: walker's four tasks to 200k steps (the oracle is one
  TD3 per task, each on its own random streams, all four trained side by side to each evaluation step).
  FB's points also hold, per task, its successor mass F(s, pi(s, z), z)^T E[B] (``successor_mass``):
  1 / (1 - gamma) once F and B have converged, so the curve says whether FB converges with more steps or
  stays wrong.
- ``maze-sc-gamma995``: ``maze-sc`` with psi's discount 0.995 (the goal reacher's stays 0.99), to 100k: does
  a longer horizon let the plain policy reach the far rooms (``maze_goal_distance.py``)?
- ``maze-sc-psi-phi``: ``maze-sc`` with psi's heads also seeing the state's cluster (``psi_sees_features`` of
  ``levers.py``), to 100k: ``psi_waypoints.py`` finds psi promising an adjacent cluster's time to a policy
  resting outside it; can a psi that knows the cluster it is in keep its promises?

Each evaluation point is written to ``results/learning_curves/<run>-seed<k>.json`` as soon as it exists,
with the commit that trained it, the machine and the dataset's digest. The training state (model,
optimisers, every random generator, the K-Means empty counters) is checkpointed at each point under
``runs/learning_curves/<run>/checkpoint/`` (outside git) and removed when the run is complete: a run stopped
at any time resumes from its last point and gives the same numbers as an uninterrupted one on the same
machine (the evaluation does not touch the training's random streams). A point's models are those one
``learn`` call to that step trains (the oracle: each task's TD3 trained alone, as the grid's oracle job of the
task and seed). A resumed run refuses data whose digest differs from the one it started on. A run whose json has
points but whose checkpoint is gone (a fresh checkout) starts again from step 0, keeping the earlier points
under ``previous`` and marking each new point that repeats one (``same_as_previous``): the rerun checks the
curve's reproducibility. Points past the step of an older checkpoint (one left from an earlier copy of the
run) rerun from it and are compared the same way.

Run (one torch thread per run, two runs use the two cores)::

    OMP_NUM_THREADS=1 python benchmarks/studies/learning_curves.py run maze-sc --seed 0
    OMP_NUM_THREADS=1 python benchmarks/studies/learning_curves.py run walker-sc --seed 0 --steps 100000
    python benchmarks/studies/learning_curves.py report      # README.md table + curves.png from every run's json

``--steps`` stops a run early (a later call continues it); ``--allow-dirty`` trains from a tree with
uncommitted changes (refused otherwise: every point names a clean commit).
"""

from __future__ import annotations

import argparse
import datetime
import json
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from levers import LeverSCTD3
from tqdm.auto import tqdm

from sb3_sc import FBTD3, SCTD3, HierarchicalSC, pipeline
from sb3_sc.common.datasets import reward_samples
from sb3_sc.common.io import atomic_path, write_json, write_text
from sb3_sc.common.machine import describe_machine
from sb3_sc.evaluation import evaluate_zero_shot
from sb3_sc.experiments.algorithms import ALGORITHMS, fit_oracle, offline_td3, oracle_model
from sb3_sc.experiments.grid import dataset_folder, dataset_spec
from sb3_sc.experiments.provenance import git_revision
from sb3_sc.features.clustering import OnlineKMeans
from sb3_sc.zoo import RUN_KEYS

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results" / "learning_curves"
PRESET = "cpu"
DEVICE = "cpu"  # the checkpoints keep CPU random streams only: a resumed run reproduces on the CPU
EPISODES = 10
STEPS_SHOWN = (10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 150, 200, 300)  # thousands of gradient steps: the columns,
# with each run's last point beside them
MAZE_GOALS = tuple(f"goal_{i:02d}" for i in range(20))
WALKER_TASKS = ("stand", "walk", "run", "flip")


@dataclass(frozen=True)
class Curve:
    """One learning curve.

    :param env_id: the env (its dataset: the grid's, from the cpu preset)
    :param algo: a name of the zero-shot grid's algorithms (``sc``, ``fb``, ``oracle``)
    :param steps: gradient steps at the end of the curve
    :param eval_every: gradient steps between two evaluations
    :param tasks: the tasks evaluated (the oracle trains one TD3 per task)
    :param planning_modes: the planning agent's modes evaluated beside the plain policy (SC only)
    :param overrides: values that differ from the cpu preset (a variant of the agent)
    :param levers: study levers of ``levers.py`` (SC only: the agent is then a ``LeverSCTD3``)
    """

    env_id: str
    algo: str
    steps: int
    eval_every: int
    tasks: tuple[str, ...]
    planning_modes: tuple[str, ...] = ()
    overrides: dict[str, Any] = field(default_factory=dict)
    levers: dict[str, Any] = field(default_factory=dict)


CURVES = {
    "maze-sc": Curve("SC/point_mass_maze-v0", "sc", 300_000, 10_000, MAZE_GOALS, ("switch", "plan")),
    # psi's horizon 200 steps (the goal reacher's stays 100): a reward 400 steps away keeps 13% of its value, not 2%
    "maze-sc-gamma995": Curve("SC/point_mass_maze-v0", "sc", 100_000, 10_000, MAZE_GOALS, ("plan",),
                              {"gamma": 0.995, "goal_reacher_kwargs": {"gamma": 0.99}}),
    # psi's heads also see the state's cluster: psi_waypoints found psi blurring the clusters' edges
    "maze-sc-psi-phi": Curve("SC/point_mass_maze-v0", "sc", 100_000, 10_000, MAZE_GOALS, ("plan",),
                             levers={"psi_sees_features": True}),
    "walker-sc": Curve("SC/walker-v0", "sc", 200_000, 10_000, WALKER_TASKS),
    "walker-fb": Curve("SC/walker-v0", "fb", 200_000, 10_000, WALKER_TASKS),
    "walker-oracle": Curve("SC/walker-v0", "oracle", 200_000, 10_000, WALKER_TASKS),
}


# --- the training state ----------------------------------------------------------------------


def global_streams() -> dict[str, Any]:
    """torch's and NumPy's global generators, where SB3's TD3 draws its minibatches and noise."""
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state()}


def set_global_streams(streams: dict[str, Any]) -> None:
    torch.set_rng_state(streams["torch"])
    np.random.set_state(streams["numpy"])


def random_state(models: dict[str, Any]) -> dict[str, Any]:
    """Every random stream and unsaved buffer training reads: torch's and NumPy's global generators (SB3's
    replay buffer samples with NumPy), each zero-shot model's sampler generator, and the K-Means counters
    of empty clusters (a buffer SB3's save leaves out)."""
    state: dict[str, Any] = global_streams()
    for name, model in models.items():
        sampler = getattr(model, "sampler", None)
        if sampler is not None:
            state[f"{name}/sampler"] = sampler.generator.get_state()
        clusterer = getattr(getattr(model, "policy", None), "clusterer", None)
        if isinstance(clusterer, OnlineKMeans):
            state[f"{name}/empty_for"] = clusterer.empty_for.clone()
    return state


def restore_random_state(models: dict[str, Any], state: dict[str, Any]) -> None:
    """Undo :func:`random_state`'s reading: put every stream back where it was."""
    set_global_streams(state)
    for name, model in models.items():
        if f"{name}/sampler" in state:
            model.sampler.generator.set_state(state[f"{name}/sampler"])
        if f"{name}/empty_for" in state:
            model.policy.clusterer.empty_for.copy_(state[f"{name}/empty_for"])


@contextmanager
def untouched_random_state(models: dict[str, Any]) -> Iterator[None]:
    """Whatever runs inside (an evaluation) leaves the training's random streams as it found them."""
    state = random_state(models)
    try:
        yield
    finally:
        restore_random_state(models, state)


class Trainer:
    """The models of one run, trained in segments to any gradient step and checkpointed between them.

    :param models: name -> model (the task's name for the oracle's TD3s, the algorithm's otherwise)
    :param folder: the checkpoint folder
    :param logs: the oracles' progress.csv folders (one per task)
    :param overrides: values that differ from the cpu preset (a curve's variant, the tests' tiny networks)
    :param rewards: the oracle's: task -> a reward per transition of ``data`` to train on instead of the task's
        true one (``feature_oracle.py``)

    The oracle's TD3s draw from the global generators; each keeps its own copy of them (``streams``), taken when
    it is built and swapped in while it trains, so that each task's oracle at a step is the grid's oracle job of
    that task trained to it alone, whatever the other tasks and ``eval_every``.
    """

    def __init__(self, curve: Curve, data: Any, seed: int, folder: Path, logs: Path,
                 overrides: dict[str, Any] | None = None, rewards: dict[str, np.ndarray] | None = None) -> None:
        self.curve, self.data, self.seed, self.folder, self.logs = curve, data, seed, folder, logs
        self.rewards = rewards
        self.digest = data.digest()
        self.config = ALGORITHMS[curve.algo].configure(curve.env_id, PRESET, overrides or {})
        self.streams: dict[str, dict[str, Any]] = {}
        self.models = self._build()

    def _build(self) -> dict[str, Any]:
        curve = self.curve
        if curve.algo == "oracle":
            oracles = {}
            for task in curve.tasks:
                oracles[task] = self._oracle(task)
                self.streams[task] = global_streams()  # where the grid's oracle job of the task starts training
            return oracles
        if curve.levers:
            return {curve.algo: self._agent(LeverSCTD3, **curve.levers)}
        return {curve.algo: self._agent({"sc": SCTD3, "fb": FBTD3}[curve.algo])}

    def _oracle(self, task: str) -> Any:
        """SB3's TD3 on the task's true reward, or on ``rewards[task]``."""
        if self.rewards is not None:
            return offline_td3(gym.make(self.curve.env_id, task=task), self.data, self.rewards[task], self.config,
                               self.seed, self.logs / task, DEVICE)
        return oracle_model(self.curve.env_id, self.data, task, self.config, self.seed, self.logs / task,
                            device=DEVICE)

    def _agent(self, cls: type, **extra: Any) -> Any:
        """A ``cls`` agent of the curve's configuration on its data (``extra``: keywords beside it)."""
        kwargs = {k: v for k, v in self.config.items() if k not in (*RUN_KEYS, "policy")}
        return cls("MlpPolicy", gym.make(self.curve.env_id), dataset=self.data, seed=self.seed, verbose=0,
                   device=DEVICE, **kwargs, **extra)

    @property
    def step(self) -> int:
        return int(next(iter(self.models.values()))._n_updates)

    def train_to(self, step: int) -> None:
        """Train every model to ``step`` gradient steps (from where it is); each oracle on its own streams."""
        for name, model in self.models.items():
            more = step - int(model._n_updates)
            if self.curve.algo == "oracle":
                set_global_streams(self.streams[name])
                fit_oracle(model, more)
                self.streams[name] = global_streams()
            else:
                model.learn(more, reset_num_timesteps=False)

    def save(self) -> None:
        """Checkpoint the models (``<name>-<step>.zip``), then the random state and the data's digest
        (``state.pt``, which names the step), then remove the zips of other steps: a run killed at any moment
        of it finds a whole checkpoint, this one or the one before, never the models of one step beside the
        state of another."""
        step = self.step
        for name, model in self.models.items():
            with atomic_path(self.folder / f"{name}-{step}.zip") as tmp:
                model.save(tmp)
        with atomic_path(self.folder / "state.pt") as tmp:
            torch.save({"step": step, "random": random_state(self.models), "streams": self.streams,
                        "digest": self.digest}, tmp)
        for old in set(self.folder.glob("*.zip")) - {self.folder / f"{name}-{step}.zip" for name in self.models}:
            old.unlink()

    def load(self) -> bool:
        """Resume from the checkpoint folder; False when it holds none.

        :raises SystemExit: the checkpoint was trained on other data, or is an oracle's whose TD3s shared the
            global streams (written before each kept its own)
        """
        state_file = self.folder / "state.pt"
        if not state_file.exists():
            return False
        state = torch.load(state_file, weights_only=False)
        if state.get("digest", self.digest) != self.digest:
            raise SystemExit(f"{self.folder} was trained on dataset {state['digest']}, not {self.digest}: delete it "
                             "to restart the run")
        if self.curve.algo == "oracle" and not state.get("streams"):
            raise SystemExit(f"{self.folder} is an oracle checkpoint whose TD3s shared one random stream (older "
                             "code): it cannot go on as the grid's oracles would; delete it to restart the run")
        for name, model in self.models.items():
            zip_file = self.folder / f"{name}-{state['step']}.zip"
            if not zip_file.exists():  # a checkpoint written before the zips were named by step
                zip_file = self.folder / f"{name}.zip"
            model.set_parameters(str(zip_file), exact_match=True)
            model._n_updates = model.num_timesteps = state["step"]
        restore_random_state(self.models, state["random"])
        self.streams = state.get("streams", {})
        return True

    def remove(self) -> None:
        """Delete the checkpoint, its state first (a kill on the way leaves no state beside missing models)."""
        (self.folder / "state.pt").unlink(missing_ok=True)
        shutil.rmtree(self.folder, ignore_errors=True)


# --- evaluation ------------------------------------------------------------------------------


def evaluate(trainer: Trainer) -> dict[str, dict[str, dict[str, Any]]]:
    """agent -> task -> {return, success}: the grid's evaluation of the run's models at their current step."""
    curve, seed = trainer.curve, trainer.seed
    with untouched_random_state(trainer.models):
        if curve.algo == "oracle":
            results: dict[str, dict[str, dict[str, Any]]] = {"oracle": {}}
            for task, model in trainer.models.items():
                results["oracle"].update(evaluate_zero_shot(model, curve.env_id, [task], n_episodes=EPISODES,
                                                            seed=seed, conditions={task: np.zeros(0, np.float32)}))
            return _summaries(results)
        model = trainer.models[curve.algo]
        agents: dict[str, Any] = {curve.algo: model}
        for mode in curve.planning_modes:
            agents[mode] = HierarchicalSC(model, mode=mode, seed=seed)
        summaries = _summaries({name: evaluate_zero_shot(agent, curve.env_id, list(curve.tasks), n_episodes=EPISODES,
                                                         seed=seed) for name, agent in agents.items()})
        if isinstance(model, FBTD3):
            for task, mass in successor_masses(model, curve.tasks, seed).items():
                summaries[curve.algo][task]["successor_mass"] = mass
        return summaries


def successor_masses(model: FBTD3, tasks: tuple[str, ...], seed: int) -> dict[str, float]:
    """Per task, the mean over 1,000 of the reward samples' states of ``FBTD3.successor_mass`` (rho: the
    samples' states) at the z the evaluation infers from them: 1 / (1 - gamma) once F and B have converged."""
    masses = {}
    for task in tasks:
        next_obs, rewards = reward_samples(model.dataset, task, seed=seed)  # as many as the evaluation infers from
        z = model.infer_task(next_obs, rewards)
        masses[task] = float(model.successor_mass(next_obs[:1_000], next_obs, z).mean())
    return masses


def _summaries(results: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, dict[str, Any]]]:
    return {agent: {task: {"return": r["return"], "success": r["success"]} for task, r in tasks.items()}
            for agent, tasks in results.items()}


# --- a run -----------------------------------------------------------------------------------


def run_name(name: str, seed: int) -> str:
    return f"{name}-seed{seed}"


def machine() -> str:
    """The CPU model (other CPUs give other numbers: torch picks its kernels by CPU), cores and torch threads."""
    described = describe_machine()
    return f"{described['cpu']}, {described['cores']} cores, {described['threads']} torch thread(s)"


def clean_revision(allow_dirty: bool) -> dict[str, Any]:
    """The checkout's commit (:func:`~sb3_sc.experiments.provenance.git_revision`).

    :raises SystemExit: a tree with uncommitted changes, or one git cannot read, unless ``allow_dirty``
    """
    revision = git_revision()
    if revision["dirty"] is not False and not allow_dirty:
        why = "has uncommitted changes: commit them" if revision["dirty"] else "is a checkout git cannot read: fix git"
        raise SystemExit(f"the tree {why} (every point names the commit that trained it) or pass --allow-dirty")
    return revision


def run(name: str, seed: int, stop: int | None, allow_dirty: bool, data_root: Path, results: Path) -> Path:
    """Train and evaluate ``name`` at ``seed`` from where it stopped to ``stop`` (default: the curve's end)."""
    curve = CURVES[name]
    revision, stop = clean_revision(allow_dirty), checked_stop(curve, stop, name)
    spec = dataset_spec(curve.env_id, PRESET, {})
    data = pipeline.dataset_for(curve.env_id, {"dataset": spec}, dataset_folder(data_root, curve.env_id, spec),
                                  spec["seed"])
    folder = ROOT / "runs" / "learning_curves" / run_name(name, seed)
    trainer = Trainer(curve, data, seed, folder / "checkpoint", folder / "logs", curve.overrides)

    def fresh() -> dict[str, Any]:
        config = {k: v for k, v in trainer.config.items() if k != "n_timesteps"}
        return {"curve": name, "seed": seed, "env_id": curve.env_id, "algo": curve.algo, "preset": PRESET,
                "config": config, "episodes": EPISODES, "tasks": list(curve.tasks),
                "dataset": {**spec, "digest": trainer.digest}, "points": []}

    return train_run(trainer, results / f"{run_name(name, seed)}.json", fresh, stop, revision, run_name(name, seed))


def checked_stop(curve: Curve, stop: int | None, label: str) -> int:
    """The step a run stops at: ``stop``, at most the curve's end (None: the end).

    :raises SystemExit: ``stop`` off the curve's evaluation grid
    """
    stop = curve.steps if stop is None else min(stop, curve.steps)
    if stop < curve.eval_every or stop % curve.eval_every:
        raise SystemExit(f"--steps {stop}: a multiple of {label}'s evaluation interval, {curve.eval_every:,}")
    return stop


def train_run(trainer: Trainer, out: Path, fresh: Callable[[], dict[str, Any]], stop: int, revision: dict[str, Any],
              label: str) -> Path:
    """Train ``trainer``'s run from its checkpoint to ``stop`` (:func:`checked_stop`), evaluating and checkpointing
    at each point, and write each point to the json ``out`` as soon as it exists.

    :param fresh: the record of a run that has none yet (``points`` empty, ``dataset`` with the data's digest)
    :param revision: the commit each point names (:func:`clean_revision`)
    :raises SystemExit: ``out`` or the checkpoint holds a run of other data
    """
    curve = trainer.curve
    record = json.loads(out.read_text()) if out.exists() else None
    if record is not None and record["dataset"]["digest"] != trainer.digest:
        raise SystemExit(f"{out} was trained on dataset {record['dataset']['digest']}; {trainer.data.path} is "
                         f"{trainer.digest} (another machine collected other data): delete the run's json and "
                         "checkpoint to restart")
    resumed = trainer.load()
    if record is not None and record["points"] and not resumed:
        if record["points"][-1]["step"] >= curve.steps:
            return out  # complete: its checkpoint was removed on purpose
        keep_points_to(record, 0)  # no checkpoint here: start again from 0, its points kept to compare with
    if record is None:
        record = fresh()
    points = keep_points_to(record, trainer.step)
    steps = [s for s in range(curve.eval_every, stop + 1, curve.eval_every) if s > trainer.step]
    if trainer.step > 0 and (not points or points[-1]["step"] != trainer.step):
        steps.insert(0, trainer.step)  # the checkpoint's own point was never written
    for step in tqdm(steps, desc=label, unit="point"):
        start = time.perf_counter()
        trainer.train_to(step)
        trained = time.perf_counter() - start
        results_now = evaluate(trainer)
        trainer.save()
        points.append({"step": step, "commit": revision["commit"], "dirty": revision["dirty"],
                       "machine": machine(), "train_s": round(trained, 1),
                       "eval_s": round(time.perf_counter() - start - trained, 1),
                       "finished": datetime.datetime.now().isoformat(timespec="seconds"), "agents": results_now})
        earlier = {p["step"]: p["agents"] for p in record.get("previous", [])}
        if step in earlier:
            points[-1]["same_as_previous"] = earlier[step] == json.loads(json.dumps(results_now))
        write_json(out, record)
        tqdm.write(f"{label} at {step}: {headline(curve, results_now)}")
    if trainer.step >= curve.steps:  # complete: the curve is the result, the checkpoint is no longer needed
        trainer.remove()
    return out


def keep_points_to(record: dict[str, Any], step: int) -> list[dict[str, Any]]:
    """Keep ``record``'s points up to the checkpoint's ``step``; those past it rerun, so they move to
    ``previous`` (replacing any there of the same step), where the rerun's points are compared with them."""
    past = [p for p in record["points"] if p["step"] > step]
    if past:
        earlier = {p["step"]: p for p in record.get("previous", [])} | {p["step"]: p for p in past}
        record["previous"] = [earlier[s] for s in sorted(earlier)]
    record["points"] = [p for p in record["points"] if p["step"] <= step]
    return record["points"]


def headline(curve: Curve, agents: dict[str, dict[str, dict[str, Any]]]) -> str:
    """One line per point: goal success on the mazes, mean return elsewhere, per agent."""
    parts = []
    for agent, tasks in agents.items():
        successes = [r["success"] for r in tasks.values() if r["success"] is not None]
        value = f"{100 * np.mean(successes):.0f}% of goals" if successes else \
            f"return {np.mean([r['return'] for r in tasks.values()]):.1f}"
        parts.append(f"{agent} {value}")
    return ", ".join(parts)


# --- the report ------------------------------------------------------------------------------


def load_runs(results: Path) -> list[dict[str, Any]]:
    return [json.loads(p.read_text()) for p in sorted(results.glob("*-seed*.json"))
            if not p.name.startswith(".")]  # not a temporary file that a killed write left


def series(run: dict[str, Any], agent: str, score: Callable[[dict[str, dict[str, Any]]], float]) \
        -> tuple[np.ndarray, np.ndarray]:
    points = [p for p in run["points"] if agent in p["agents"]]
    return np.array([p["step"] for p in points]), np.array([score(p["agents"][agent]) for p in points])


def goal_success(tasks: dict[str, dict[str, Any]]) -> float:
    return 100 * float(np.mean([r["success"] for r in tasks.values()]))


def mean_return(tasks: dict[str, dict[str, Any]]) -> float:
    return float(np.mean([r["return"] for r in tasks.values()]))


def share_of_oracle(tasks: dict[str, dict[str, Any]], oracle: dict[str, dict[str, Any]]) -> float:
    """% of the oracle: the mean over tasks of return / the oracle's return at the same step (the grid's)."""
    return float(100 * np.mean([tasks[t]["return"] / oracle[t]["return"] for t in tasks]))


def oracle_share(run: dict[str, Any], agent: str, oracle: dict[int, dict[str, dict[str, Any]]]) \
        -> tuple[np.ndarray, np.ndarray]:
    """:func:`share_of_oracle` at every step of ``run`` that the oracle's curve has."""
    points = [p for p in run["points"] if agent in p["agents"] and p["step"] in oracle]
    return (np.array([p["step"] for p in points]),
            np.array([share_of_oracle(p["agents"][agent], oracle[p["step"]]) for p in points]))


END_POINTS = 5  # the points a curve's end averages: one point swings with the policy (and the oracle's) step to step


def end_shares(runs: list[dict[str, Any]], oracles: dict[int, dict[int, Any]]) -> list[str]:
    """Per walker agent, its share of the oracle at the end of each seed's curve: the mean of the shares at its
    last :data:`END_POINTS` points that the oracle's curve of the seed has (a line each, then the mean over seeds
    where there are several)."""
    shares: dict[tuple[str, str], list[tuple[int, float, int, int]]] = {}
    for r in runs:
        if r["algo"] == "oracle" or r["seed"] not in oracles or r["env_id"].startswith("SC/point_mass_maze"):
            continue
        for agent in r["points"][0]["agents"] if r["points"] else []:
            steps, share = oracle_share(r, agent, oracles[r["seed"]])
            if len(steps) >= END_POINTS:
                shares.setdefault((r["curve"], agent), []).append(
                    (r["seed"], float(share[-END_POINTS:].mean()), int(steps[-END_POINTS]), int(steps[-1])))
    lines = []
    for (curve, agent), by_seed in shares.items():
        cells = "; ".join(f"s{seed} {share:.0f}% ({first // 1000}k-{last // 1000}k)" for seed, share, first, last
                          in by_seed)
        mean = f"; mean over {len(by_seed)} seeds {np.mean([s for _, s, _, _ in by_seed]):.0f}%" \
            if len(by_seed) > 1 else ""
        lines.append(f"- {curve} {agent}, share of the oracle at the curve's end (mean of its last {END_POINTS} "
                     f"points' shares): {cells}{mean}.")
    return [*lines, ""] if lines else []


def report(results: Path) -> None:
    """``README.md`` (question, command, table, figure) and ``curves.png`` from every run's json."""
    runs = load_runs(results)
    lines = ["# Learning curves past the cpu budget", "",
             "Zero-shot quality against gradient steps (the cpu preset trains 20-40k). Written by "
             "`python benchmarks/studies/learning_curves.py report` from the per-run json files beside it; each run is "
             "trained by `OMP_NUM_THREADS=1 python benchmarks/studies/learning_curves.py run <curve> --seed <k>` "
             "(see the script's docstring). 10 episodes per task from the standard start; the maze's numbers "
             "are success over its 20 evaluation goals, walker's the mean return over stand, walk, run and flip "
             "and the share of the oracle (SB3 TD3 trained on each task's true reward, as many steps, same data).",
             ""]
    oracles = {r["seed"]: {p["step"]: p["agents"]["oracle"] for p in r["points"]}
               for r in runs if r["curve"] == "walker-oracle"}
    shown = sorted(set(STEPS_SHOWN) | {r["points"][-1]["step"] // 1000 for r in runs if r["points"]})
    lines += ["| run | agent | " + " | ".join(f"{k}k" for k in shown) + " | commits | "
              "machine | dataset |", "|---|---|" + "---:|" * len(shown) + "---|---|---|"]
    for r in runs:
        for agent in r["points"][0]["agents"] if r["points"] else []:
            by_step = {p["step"]: p["agents"][agent] for p in r["points"] if agent in p["agents"]}
            cells = []
            for k in shown:
                tasks = by_step.get(1000 * k)
                if tasks is None:
                    cells.append("")
                elif r["env_id"].startswith("SC/point_mass_maze"):
                    cells.append(f"{goal_success(tasks):.0f}%")
                else:
                    oracle = oracles.get(r["seed"], {}).get(1000 * k)
                    share = "" if oracle is None or agent == "oracle" else f" ({share_of_oracle(tasks, oracle):.0f}%)"
                    cells.append(f"{mean_return(tasks):.0f}{share}")
            commits = sorted({(p["commit"] or "unknown")[:7] + ("+dirty" if p["dirty"] else "") for p in r["points"]})
            machines = sorted({p["machine"] for p in r["points"]})
            lines.append(f"| {r['curve']} s{r['seed']} | {agent} | " + " | ".join(cells) +
                         f" | {', '.join(commits)} | {'; '.join(machines)} | {r['dataset']['digest']} |")
    lines += ["", "Walker cells: mean return; in brackets its share of the oracle's at the same step, where the "
              "walker-oracle curve of that seed has the step.", "", *end_shares(runs, oracles)]
    for r in runs:  # FB's successor measure: its total mass F^T E[B] is 1 / (1 - gamma) once it has converged
        fb_points = [p["agents"]["fb"] for p in r["points"]] if r["algo"] == "fb" else []
        masses = [(p["step"], np.mean([t["successor_mass"] for t in fb.values()]))
                  for p, fb in zip(r["points"], fb_points) if all("successor_mass" in t for t in fb.values())]
        if masses:
            lines += [f"{r['curve']} s{r['seed']}, FB's successor mass F(s, pi(s, z), z)^T E[B] (mean over the "
                      f"tasks; {1 / (1 - r['config']['gamma']):.0f} when converged): "
                      + ", ".join(f"{step:,} {mass:.1f}" for step, mass in masses) + ".", ""]
    lines += ["![learning curves](curves.png)", ""]
    if (results / "goal_distance.md").exists():
        lines += ["Which maze goals the plain SC policy misses, against their distance from the start: "
                  "[goal_distance.md](goal_distance.md) (`benchmarks/studies/maze_goal_distance.py`).", ""]
    write_text(results / "README.md", "\n".join(lines))
    plot(runs, oracles, results / "curves.png")


AGENT_COLOURS = {"sc": "C0", "switch": "C1", "plan": "C2", "fb": "C3", "oracle": "C4"}
SEED_STYLES = ("-", "--", ":")


def plot(runs: list[dict[str, Any]], oracles: dict[int, dict[int, Any]], path: Path) -> None:
    """Four panels: ``maze-sc`` per agent and seed; the maze variants beside ``maze-sc``'s mean plain policy;
    walker's mean return; walker's share of the oracle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ((maze, variants), (walker, share)) = plt.subplots(2, 2, figsize=(14, 9))
    variant_runs = [r for r in runs if r["env_id"].startswith("SC/point_mass_maze") and r["curve"] != "maze-sc"]
    for r in runs:
        style = SEED_STYLES[r["seed"] % len(SEED_STYLES)]
        for agent in sorted({a for p in r["points"] for a in p["agents"]}):
            colour, label = AGENT_COLOURS.get(agent), f"{agent} s{r['seed']}"
            if r["curve"] == "maze-sc":
                maze.plot(*series(r, agent, goal_success), ls=style, color=colour, marker=".", label=label)
            elif r in variant_runs:
                variants.plot(*series(r, agent, goal_success), ls="-" if agent == "sc" else "--", marker=".",
                              color=f"C{variant_runs.index(r) + 3}", label=f"{r['curve']} {label}")
            else:
                walker.plot(*series(r, agent, mean_return), ls=style, color=colour, marker=".", label=label)
                if agent != "oracle" and r["seed"] in oracles:
                    share.plot(*oracle_share(r, agent, oracles[r["seed"]]), ls=style, color=colour, marker=".",
                               label=label)
    plain = [dict(zip(*series(r, "sc", goal_success), strict=True)) for r in runs if r["curve"] == "maze-sc"]
    shared = sorted(set.intersection(*(set(s) for s in plain))) if plain else []
    if shared:
        variants.plot(shared, [float(np.mean([s[k] for s in plain])) for k in shared], color="black", marker=".",
                      label=f"maze-sc sc, mean of {len(plain)} seeds")
    for ax, title, ylabel in ((maze, "four-room maze: maze-sc", "% of the 20 goals reached"),
                              (variants, "four-room maze: variants", "% of the 20 goals reached"),
                              (walker, "walker (4 tasks)", "mean return"),
                              (share, "walker", "% of the oracle")):
        ax.set(title=title, xlabel="gradient steps", ylabel=ylabel)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8, ncol=2)
    if not share.lines:
        share.text(0.5, 0.5, "no walker-oracle run yet", ha="center", va="center", transform=share.transAxes)
    share.axhline(70, color="grey", ls="--", lw=1)
    for ax in (maze, variants):
        ax.axhline(60, color="grey", ls="--", lw=1)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser("run", help="train and evaluate one curve from where it stopped")
    run_parser.add_argument("curve", choices=list(CURVES))
    run_parser.add_argument("--seed", type=int, default=0)
    run_parser.add_argument("--steps", type=int, help="stop at this gradient step (default: the curve's end)")
    run_parser.add_argument("--allow-dirty", action="store_true", help="train from a tree with uncommitted changes")
    run_parser.add_argument("--data", type=Path, default=ROOT / "data" / "zero_shot", help="dataset folders")
    run_parser.add_argument("--results", type=Path, default=RESULTS)
    report_parser = commands.add_parser("report", help="write README.md and curves.png from the runs")
    report_parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args()
    if args.command == "run":
        torch.set_num_threads(1)
        run(args.curve, args.seed, args.steps, args.allow_dirty, args.data, args.results)
    report(args.results)


if __name__ == "__main__":
    main()
