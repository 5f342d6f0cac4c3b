"""The sb3-sc command: collect, dataset info, train, evaluate and the demo; what it says to a mistake."""

import argparse
import json
import shlex
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from sb3_sc import SCTD3, OfflineDataset
from sb3_sc.cli import build_parser, main
from sb3_sc.cli.usage import UsageError, _trained_on

MAZE = "SC/point_mass_maze-v0"


def test_collect_and_info(tmp_path, capsys):
    out = tmp_path / "maze"
    assert main(["collect", "--env", "SC/point_mass_maze-v0", "--steps", "1500", "--policy", "ou", "--seed", "1",
                 "--out", str(out)]) == 0
    data = OfflineDataset.load(out)
    assert len(data) == 1500 and data.domain == "point_mass_maze"
    capsys.readouterr()
    assert main(["dataset", "info", str(out), "--heatmap", str(tmp_path / "cov.png")]) == 0
    printed = capsys.readouterr().out
    summary = json.loads(printed[: printed.rindex("}") + 1])
    assert summary["transitions"] == 1500 and summary["episodes"] == 2
    assert 0 < summary["visited_free_fraction"] < 1
    assert (tmp_path / "cov.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_collect_same_seed_same_data(tmp_path):
    for name in ("a", "b"):
        main(["collect", "--env", "SC/cheetah-v0", "--steps", "50", "--seed", "4", "--out", str(tmp_path / name)])
    a, b = OfflineDataset.load(tmp_path / "a"), OfflineDataset.load(tmp_path / "b")
    assert (a.observation_rows == b.observation_rows).all() and (a.physics_rows == b.physics_rows).all()


def test_collect_refuses_to_overwrite(tmp_path, capsys):
    args = ["collect", "--env", "SC/point_mass_maze-v0", "--steps", "10", "--out", str(tmp_path / "d")]
    main(args)
    capsys.readouterr()
    assert main(args) == 2
    assert capsys.readouterr().err == (f"sb3-sc collect: error: {tmp_path / 'd'} already exists "
                                       "(pass --overwrite to replace it)\n")
    assert main([*args, "--overwrite"]) == 0


def test_train_and_evaluate_commands(maze_dataset, tmp_path, capsys):
    maze_dataset.save(tmp_path / "data")
    run = tmp_path / "run"
    assert main(["train", "--env", "SC/point_mass_maze-v0", "--dataset", str(tmp_path / "data"), "--out", str(run),
                 "--steps", "20", "--seed", "0", "--evaluate", "--episodes", "1"]) == 0
    for name in ("model.zip", "progress.csv", "training_curves.png", "report.md", "report.json"):
        assert (run / name).exists(), name
    report = json.loads((run / "report.json").read_text())
    assert len(report["tasks"]) == 24 and report["tasks"]["goal_00"]["success"] in (0.0, 1.0)
    assert main(["evaluate", "--model", str(run / "model.zip"), "--env", "SC/point_mass_maze-v0",
                 "--tasks", "goal_03", "--episodes", "1", "--out", str(tmp_path / "eval")]) == 0
    assert "| goal_03 |" in (tmp_path / "eval" / "report.md").read_text()


TINY_NETS = "policy_kwargs:{hidden_dim: 32, branch_dim: 16, encoder_hidden_dim: 32}"


@pytest.mark.parametrize(("env", "reward"), [("PointMaze_UMaze-v3", None), ("HalfCheetah-v5", "run_backward")])
def test_any_env_from_the_shell(tmp_path, monkeypatch, env, reward):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cli_rewards.py").write_text("def run_backward(next_obs):\n    return -next_obs[:, 8]\n")
    assert main(["collect", "--env", env, "--steps", "400", "--seed", "0", "--out", "data"]) == 0
    assert main(["train", "--env", env, "--dataset", "data", "--out", "run", "--steps", "5", "--seed", "0",
                 "--hyperparams", TINY_NETS]) == 0
    chosen = (tmp_path / "run" / "preset.yml").read_text()  # --preset auto: the env's episode length sets gamma
    gamma = "gamma: 0.966667" if env.startswith("PointMaze") else "gamma: 0.99"
    assert "n_clusters: 10" in chosen and gamma in chosen
    argv = ["evaluate", "--model", "run/model.zip", "--env", env, "--episodes", "1", "--out", "eval"]
    assert main(argv + (["--reward", f"cli_rewards:{reward}"] if reward else [])) == 0
    report = json.loads((tmp_path / "eval" / "report.json").read_text())
    assert set(report["agents"]) == {"SC policy", "planning agent", "random"}
    assert f"Measured on {report['machine']['cpu']}, " in (tmp_path / "eval" / "report.md").read_text()
    assert report["task"] == (f"cli_rewards:{reward}" if reward else "the env's goals (compute_reward)")
    assert (report["agents"]["random"]["success"] is None) == (reward is not None)  # PointMaze reports success
    assert "part by part" not in (tmp_path / "eval" / "report.md").read_text()  # scored by another reward
    assert ("The features' fit of the task" in (tmp_path / "eval" / "report.md").read_text()) == (reward is not None)
    if reward is not None:  # on the env's own reward, MuJoCo's parts of it
        assert main([*argv[:-1], "own"]) == 0
        assert "| `reward_ctrl` | `reward_forward` |" in (tmp_path / "own" / "report.md").read_text()
        own = json.loads((tmp_path / "own" / "report.json").read_text())  # the recorded reward: CostAwareSC too
        assert set(own["agents"]) == {"SC policy", "planning agent", "cost-aware SC", "random"}
    if reward is None:  # the figures that need no named task, on the latent's embedding (t-SNE: slow, once)
        assert main(["viz", "--model", "run/model.zip", "--out", "viz", "--what", "clusters", "latents",
                     "reward", "--embedding", "pca"]) == 0
        assert {p.name for p in (tmp_path / "viz").iterdir()} == {"clusters.png", "latents.png", "index.html"}


def test_demo_end_to_end(maze_dataset, tmp_path):
    """The demo's every stage on a tiny budget (its dataset collected beforehand, as a rerun finds it)."""
    out = tmp_path / "demo"
    maze_dataset.save(out / "dataset")
    assert main(["demo", "--out", str(out), "--train-steps", "10", "--episodes", "1", "--seed", "0",
                 "--tasks", "goal_07"]) == 0
    for name in ("model.zip", "report.md", "report.json", "training_curves.png", "coverage.png", "maze_model.png",
                 "planner.zip", "plans_goal_07.png"):
        assert (out / name).exists(), name
    assert not (out / "plans_goal_19.png").exists()  # figures only for the tasks evaluated
    report = json.loads((out / "report.json").read_text())
    assert set(report["tasks"]) == set(report["agents"]["planning agent"]) == {"goal_07"}
    assert "planning agent: success over the 1 evaluation goal:" in (out / "report.md").read_text()
    assert report["machine"]["threads"] >= 1  # one seed, one machine: the report names it
    assert f"Measured on {report['machine']['cpu']}, " in (out / "report.md").read_text()


def tiny_model(data: Path, out: Path) -> None:
    """Save an SCTD3 trained for two steps on the dataset folder ``data`` as ``out``."""
    SCTD3("MlpPolicy", MAZE, dataset=OfflineDataset.load(data), n_clusters=8, latent_dim=4, batch_size=32, seed=0,
          policy_kwargs={"hidden_dim": 32, "branch_dim": 16, "encoder_hidden_dim": 32}).learn(2).save(out)


@pytest.fixture(scope="module")
def trained(maze_dataset, tmp_path_factory):
    """A maze dataset folder and a tiny model trained on it."""
    root = tmp_path_factory.mktemp("trained")
    maze_dataset.save(root / "data")
    tiny_model(root / "data", root / "run" / "model.zip")
    (root / "damaged.zip").write_bytes((root / "run" / "model.zip").read_bytes()[:1000])
    with zipfile.ZipFile(root / "foreign.zip", "w") as foreign:
        foreign.writestr("notes.txt", "not a model")
    return root


# Each mistake, and what the one line on stderr says. {root}: the `trained` folder.
MISTAKES = {
    "unknown env id": (["collect", "--env", "SC/nope-v0", "--steps", "10", "--out", "{root}/x"],
                       "unknown env id 'SC/nope-v0': no imported module registers it (pass --import MODULE"),
    "misspelt env id": (["train", "--env", "HalfCheetah-v6", "--dataset", "{root}/data", "--out", "{root}/r"],
                        "did you mean HalfCheetah-v5"),
    "module that does not import": (["collect", "--env", "Foo-v0", "--import", "no_such_envs", "--steps", "10",
                                     "--out", "{root}/x"], "cannot import module 'no_such_envs' to register its envs"),
    "kwargs the env does not take": (["collect", "--env", "Pendulum-v1", "--env-kwargs", "bogus:1", "--steps", "10",
                                      "--out", "{root}/x"], "Pendulum-v1: "),
    "Dict env without the asked keys": (["collect", "--env", "PointMaze_UMaze-v3", "--obs-keys", "velocity",
                                         "--steps", "10", "--out", "{root}/x"],
                                        "observation keys ['velocity'] are not in the env's Dict observation"),
    "tasks of an env that has none": (["evaluate", "--model", "{root}/run/model.zip", "--env", "Pendulum-v1",
                                       "--tasks", "goal_01", "--out", "{root}/e"],
                                      "Pendulum-v1 has none: pass --reward MODULE:FUNCTION"),
    "model of other shapes": (["evaluate", "--model", "{root}/run/model.zip", "--env", "HalfCheetah-v5", "--out",
                               "{root}/e"], "this model was trained on SC/point_mass_maze-v0, not HalfCheetah-v5"),
    "reward without a function": (["evaluate", "--model", "{root}/run/model.zip", "--env", MAZE, "--reward",
                                   "rewards_of_the_cli_tests", "--out", "{root}/e"], "expected MODULE:FUNCTION"),
    "reward module that does not import": (["evaluate", "--model", "{root}/run/model.zip", "--env", MAZE, "--reward",
                                            "no_such_rewards:f", "--out", "{root}/e"],
                                           "cannot import module 'no_such_rewards'"),
    "reward function that does not exist": (["evaluate", "--model", "{root}/run/model.zip", "--env", MAZE,
                                             "--reward", "rewards_of_the_cli_tests:nope", "--out", "{root}/e"],
                                            "has no function 'nope'"),
    "reward of the wrong shape": (["evaluate", "--model", "{root}/run/model.zip", "--env", MAZE, "--reward",
                                   "rewards_of_the_cli_tests:per_dimension", "--out", "{root}/e"],
                                  "the reward function returned shape (2500, 4), expected (2500,)"),
    "unknown preset": (["train", "--env", MAZE, "--preset", "nope", "--dataset", "{root}/data", "--out", "{root}/r"],
                       "has no preset 'nope'; known: cpu"),
    "bad hyperparameter": (["train", "--env", MAZE, "--dataset", "{root}/data", "--out", "{root}/r",
                            "--hyperparams", "learning_rate"], "hyperparameter 'learning_rate': expected key:value"),
    "dataset of another env": (["train", "--env", "SC/walker-v0", "--dataset", "{root}/data", "--out", "{root}/r"],
                               "{root}/data: collected on SC/point_mass_maze-v0, not SC/walker-v0"),
    "missing model": (["evaluate", "--model", "{root}/nope.zip", "--env", MAZE, "--out", "{root}/e"],
                      "{root}/nope.zip: no such model file"),
    "damaged model": (["evaluate", "--model", "{root}/damaged.zip", "--env", MAZE, "--out", "{root}/e"],
                      "{root}/damaged.zip: not a saved SCTD3 model (ValueError"),
    "a zip that is no model": (["evaluate", "--model", "{root}/foreign.zip", "--env", MAZE, "--out", "{root}/e"],
                               "{root}/foreign.zip: not a saved SCTD3 model ("),
    "maze model on walker": (["evaluate", "--model", "{root}/run/model.zip", "--env", "SC/walker-v0", "--out",
                              "{root}/e"], "{root}/run/model.zip: this model was trained on SC/point_mass_maze-v0, "
                                           "not SC/walker-v0"),
    "maze model on another maze of its shapes": (
        ["evaluate", "--model", "{root}/run/model.zip", "--env", "SC/pointmaze-u-v0", "--out", "{root}/e"],
        "this model was trained on SC/point_mass_maze-v0, not SC/pointmaze-u-v0"),
    "unknown task": (["evaluate", "--model", "{root}/run/model.zip", "--env", MAZE, "--tasks", "stand", "goal_01",
                      "--out", "{root}/e"], "unknown task 'stand' of SC/point_mass_maze-v0; known: reach_top_left"),
    "missing dataset folder": (["dataset", "info", "{root}/nodata"], "{root}/nodata: no such dataset folder"),
    "missing --dataset of a model": (["viz", "--model", "{root}/run/model.zip", "--dataset", "{root}/nodata",
                                      "--out", "{root}/v"], "{root}/nodata: no such dataset folder"),
    "unknown grid env": (["experiment", "zero-shot", "--envs", "nope", "--out", "{root}/z"],
                         "unknown env id 'nope': no imported module registers it"),
    "grid tasks on an env without named tasks": (["experiment", "zero-shot", "--envs", "Pendulum-v1", "--tasks",
                                                  "stand", "--out", "{root}/z"],
                                                 "Pendulum-v1 has none: its one task is its own reward"),
    "reward-mse off sb3-sc's mazes": (["experiment", "reward-mse", "--env", "Pendulum-v1", "--out", "{root}/r"],
                                      "Pendulum-v1: this command runs on sb3-sc's envs"),
    "unknown grid preset": (["experiment", "zero-shot", "--envs", "walker", "--preset", "nope", "--out", "{root}/z"],
                            "unknown preset 'nope'; known: cpu"),
    "unknown grid preset off sb3-sc's envs": (["experiment", "zero-shot", "--envs", "Pendulum-v1", "--preset", "cpuu",
                                              "--out", "{root}/z"], "unknown preset 'cpuu'; known: cpu"),
    "a folder that holds no dataset": (["train", "--env", MAZE, "--dataset", "{root}/run", "--out", "{root}/r"],
                                       "{root}/run: no episode files"),
    "hyperparameter that is not YAML": (["train", "--env", MAZE, "--dataset", "{root}/data", "--out", "{root}/r",
                                         "--hyperparams", "policy_kwargs:[64"],
                                        "hyperparameter 'policy_kwargs:[64': its value is not YAML"),
    "hyperparameter of the wrong type": (["train", "--env", MAZE, "--dataset", "{root}/data", "--out", "{root}/r",
                                          "--hyperparams", "learning_rate:abc"],
                                         "learning_rate must be a number, got 'abc'"),
    "hyperparameter the command sets": (["train", "--env", MAZE, "--dataset", "{root}/data", "--out", "{root}/r",
                                         "--hyperparams", "seed:3"], "--hyperparams seed: the command sets it"),
    "unknown viz task": (["viz", "--model", "{root}/run/model.zip", "--out", "{root}/v", "--task", "goal_99"],
                         "unknown task 'goal_99' of SC/point_mass_maze-v0"),
    "reward function that fails": (["evaluate", "--model", "{root}/run/model.zip", "--env", MAZE, "--reward",
                                    "rewards_of_the_cli_tests:fails", "--out", "{root}/e"],
                                   "--reward rewards_of_the_cli_tests:fails raised IndexError: "),
    "reward function of nan": (["evaluate", "--model", "{root}/run/model.zip", "--env", MAZE, "--reward",
                                "rewards_of_the_cli_tests:nan", "--out", "{root}/e"],
                               "the reward function returned 2500 non-finite rewards (nan or inf)"),
    "missing reward-mse model": (["experiment", "reward-mse", "--env", MAZE, "--model", "{root}/nope.zip", "--out",
                                  "{root}/r"], "{root}/nope.zip: no such model file"),
    "dataset of an unknown domain": (["dataset", "info", "{root}/data", "--domain", "walkr"], "walkr"),
    "unknown grid task": (["experiment", "zero-shot", "--envs", "walker", "--tasks", "goal_01", "--out", "{root}/z"],
                          "unknown task 'goal_01' of SC/walker-v0; known: stand, walk"),
}


@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_a_mistake_is_one_line_and_status_2(trained, capsys, monkeypatch, mistake):
    argv, says = MISTAKES[mistake]
    (trained / "rewards_of_the_cli_tests.py").write_text(
        "def per_dimension(next_obs):\n    return next_obs\n\n\ndef fails(next_obs):\n    return [][0]\n\n\n"
        "def nan(next_obs):\n    return next_obs[:, 0] * float('nan')\n")
    monkeypatch.chdir(trained)  # --reward imports from the current folder
    capsys.readouterr()
    assert main([a.format(root=trained) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"sb3-sc {argv[0]}: error: ") and err.count("\n") == 1, err
    assert says.format(root=trained) in err


def test_counts_below_one_are_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exited:
        main(["train", "--env", MAZE, "--dataset", "d", "--out", "r", "--steps", "0"])
    assert exited.value.code == 2
    assert "argument --steps: expected a whole number >= 1, got 0" in capsys.readouterr().err


def test_debug_keeps_the_traceback(trained):
    with pytest.raises(UsageError, match="no such model file"):
        main(["--debug", "evaluate", "--model", str(trained / "nope.zip"), "--env", MAZE, "--out", str(trained)])


def test_unknown_algorithm_is_one_line_and_status_2(capsys):
    assert main(["experiment", "zero-shot", "--envs", "walker", "--algos", "bogus"]) == 2
    assert "unknown algorithm 'bogus'; known: sc, " in capsys.readouterr().err
    assert main(["experiment", "zero-shot", "--envs", "walker", "--algos", "sc", "--sweep", "latent_dim"]) == 2
    assert "sweep 'latent_dim': expected key:v1,v2,..." in capsys.readouterr().err


def test_the_installed_command_exits_2_without_a_traceback(tmp_path):
    run = subprocess.run([sys.executable, "-m", "sb3_sc", "evaluate", "--model", str(tmp_path / "m.zip"), "--env",
                          MAZE, "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2 and run.stderr == f"sb3-sc evaluate: error: {tmp_path / 'm.zip'}: no such model file\n"


def test_a_model_without_its_dataset_is_checked_by_shapes(trained, tmp_path, capsys):
    shutil.copytree(trained / "data", tmp_path / "data")
    tiny_model(tmp_path / "data", tmp_path / "run" / "model.zip")
    shutil.rmtree(tmp_path / "data")
    capsys.readouterr()
    assert main(["evaluate", "--model", str(tmp_path / "run" / "model.zip"), "--env", "SC/walker-v0", "--out",
                 str(tmp_path)]) == 2
    assert "trained on SC/point_mass_maze-v0 or SC/pointmaze-four_rooms-v0 or" in capsys.readouterr().err
    assert main(["evaluate", "--model", str(tmp_path / "run" / "model.zip"), "--env", MAZE, "--out",
                 str(tmp_path)]) == 2  # its env, but the data its inference reads are gone
    gone = f"the dataset it was trained on ({tmp_path / 'data'}) is not there: pass --dataset"
    assert gone in capsys.readouterr().err
    assert _trained_on(None, (3,), (1,), MAZE, None) == ["an env of observation shape (3,) and action shape (1,)"]


def subcommands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(command words, parser) of every subcommand, nested ones included."""
    for action in parser._actions:
        for name, sub in action.choices.items() if isinstance(action, argparse._SubParsersAction) else ():
            yield (*path, name), sub
            yield from subcommands(sub, (*path, name))


def test_every_help_shows_an_example():
    commands = dict(subcommands(build_parser()))
    assert {("collect",), ("dataset", "info"), ("train",), ("evaluate",), ("demo",), ("viz",),
            ("experiment", "zero-shot")} <= set(commands)
    for words, parser in commands.items():
        example = parser.format_help().split("example:\n  ")[-1]
        assert example.startswith("sb3-sc "), words
        assert set(words) <= set(example.split()), f"{words}: the example should run that command"


def _examples(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> dict[tuple[str, ...], str]:
    """Every (sub)command's ``--help`` example, by its command path."""
    found = {}
    if parser.epilog and parser.epilog.startswith("example:"):
        found[prefix] = parser.epilog.split("example:", 1)[1].strip()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found.update(_examples(sub, (*prefix, name)))
    return found


def test_every_help_example_parses_and_its_hyperparams_are_options():
    """What ``--help`` suggests runs: each example parses, and its --hyperparams are options the model takes."""
    from sb3_sc.zoo import RUN_KEYS, load_preset, parse_hyperparams, with_overrides

    examples = _examples(build_parser())
    assert len(examples) >= 8, sorted(examples)
    for command, example in examples.items():
        words = shlex.split(example)
        assert words[0] == "sb3-sc" and tuple(words[1:1 + len(command)]) == command, example
        args = build_parser().parse_args(words[1:])  # argparse exits (status 2) on a bad example
        if getattr(args, "hyperparams", None):
            env = getattr(args, "env", None) or "SC/point_mass_maze-v0"
            preset = with_overrides(load_preset(env, getattr(args, "preset", "cpu")),
                                    parse_hyperparams(args.hyperparams))
            SCTD3.check_options(**{k: v for k, v in preset.items() if k not in RUN_KEYS})


def test_the_hyperparams_help_suggests_options_the_model_takes():
    from sb3_sc.zoo import RUN_KEYS, load_preset, parse_hyperparams, with_overrides

    train = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices["train"]
    [hyperparams] = [a for a in train._actions if a.dest == "hyperparams"]
    suggested = shlex.split(hyperparams.help.split("e.g.", 1)[1].rstrip(")"))
    preset = with_overrides(load_preset("SC/point_mass_maze-v0"), parse_hyperparams(suggested))
    SCTD3.check_options(**{k: v for k, v in preset.items() if k not in RUN_KEYS})
