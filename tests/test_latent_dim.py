"""Fig. 7's study reads n from each job's settings, takes the grid's plain SC jobs as n = 50 (the preset's), and
leaves out jobs of other settings or data (benchmarks/studies/latent_dim.py)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "studies"))
import latent_dim as ld


def job(folder: Path, algo: str, seed: int, n: int | None, walk: float, digest: str | None = "d1",
        steps: int = 20_000, env_id: str = "SC/walker-v0") -> Path:
    """A grid job's result file of SC under ``folder`` (n None: a config without latent_dim)."""
    config = {"n_clusters": 50, "n_timesteps": steps, **({"latent_dim": n} if n is not None else {})}
    record: dict[str, Any] = {
        "job": {"algo": algo, "env_id": env_id, "seed": seed, "preset": "cpu", "episodes": 10, "config": config},
        "tasks": {"walk": {"return": walk}}, "dataset_digest": digest, "commit": "abc1234def", "dirty": False}
    path = folder / algo / f"seed{seed}-{len(list(folder.glob('**/*.json'))):012x}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record))
    return path


def test_the_grids_sc_jobs_are_the_preset_point_and_other_runs_are_left_out(tmp_path: Path) -> None:
    sweep, grid = tmp_path / "sweep", tmp_path / "grid"
    job(sweep, "sc@latent_dim=25", 0, 25, 10.0)
    job(sweep, "sc@latent_dim=25", 1, 25, 11.0)
    job(sweep, "sc@latent_dim=50", 0, 50, 20.0)
    stale_variant = job(sweep, "sc@latent_dim=100", 0, 100, 70.0, steps=10_000)  # an older preset's job
    job(sweep, "sc@latent_dim=100", 1, 100, 80.0, env_id="SC/cheetah-v0")  # another env: not walker's figure
    job(grid, "sc", 0, 50, 20.0)  # the same job under the grid's name: counted once
    job(grid, "sc", 1, 50, 30.0)
    other_data = job(grid, "sc", 2, 50, 40.0, digest="d2")
    unrecorded = job(grid, "sc", 3, 50, 50.0, digest=None)
    longer = job(grid, "sc", 4, 50, 60.0, steps=40_000)
    no_n = job(grid, "sc", 5, None, 60.0)
    returns, commits, left_out = ld.load_returns(sweep, grid)
    assert returns == {25: {0: {"walk": 10.0}, 1: {"walk": 11.0}}, 50: {0: {"walk": 20.0}, 1: {"walk": 30.0}}}
    assert commits == ["abc1234def"]
    assert left_out == [f"{stale_variant} (other config.n_timesteps than the figure's)",
                        f"{other_data} (other dataset than the figure's)",
                        f"{unrecorded} (no dataset digest recorded)",
                        f"{longer} (other config.n_timesteps than the figure's)",
                        f"{no_n} (no latent_dim in its config)"]
    job(grid, "sc", 0, 50, 21.0)  # seed 0 again, another return
    with pytest.raises(ValueError, match="a second job of n = 50, seed 0 that returned otherwise"):
        ld.load_returns(sweep, grid)
