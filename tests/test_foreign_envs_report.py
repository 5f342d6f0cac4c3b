"""The foreign-env suite's gain over random (benchmarks/studies/foreign_envs.py): defined only where the oracle
beats random actions, and the report names the jobs where it does not."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "studies"))
import foreign_envs as fe


def _agents(sc: float, random: float, oracle: float | None) -> dict[str, dict[str, float]]:
    agents = {"sc": {"return": sc}, "random": {"return": random}}
    return agents if oracle is None else {**agents, "oracle": {"return": oracle}}


def test_gain_is_the_share_of_the_oracles_gain_over_random():
    assert fe.gain_share(_agents(sc=30.0, random=10.0, oracle=50.0), "sc") == pytest.approx(0.5)
    assert fe.gain_share(_agents(sc=0.0, random=10.0, oracle=50.0), "sc") == pytest.approx(-0.25)
    assert fe.gain_share(_agents(sc=30.0, random=10.0, oracle=None), "sc") is None  # a goal row: no oracle


def test_no_gain_where_the_oracle_does_no_better_than_random_and_the_report_says_which():
    below = _agents(sc=-0.5, random=125.1, oracle=-9.4)  # HalfCheetah run backward, seed 0
    assert fe.gain_share(below, "sc") is None
    done = {"halfcheetah_backward-seed0": {"agents": below},
            "halfcheetah_forward-seed0": {"agents": _agents(sc=2.2, random=-125.1, oracle=1002.4)}}
    lines = fe.oracle_below_random(done)
    assert lines[-1] == "- halfcheetah_backward-seed0: oracle -9.4, random 125.1"
    assert not any("halfcheetah_forward" in line for line in lines)
    assert fe.oracle_below_random({"halfcheetah_forward-seed0": done["halfcheetah_forward-seed0"]}) == []
