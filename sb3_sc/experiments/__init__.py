"""Experiments: the zero-shot grid runner (local and Ray backends), its report, scores and intervals."""

from sb3_sc.experiments.algorithms import (
    ALGORITHMS,
    ORACLE_POLICIES,
    Algorithm,
    fit_oracle,
    oracle_kwargs,
    oracle_model,
    train_oracle,
)
from sb3_sc.experiments.grid import make_jobs, run_zero_shot
from sb3_sc.experiments.job import Job
from sb3_sc.experiments.scores import aggregate_iqm, aggregate_mean, probability_of_improvement, stratified_bootstrap
from sb3_sc.experiments.worker import evaluate_job, execute

__all__ = ["ALGORITHMS", "ORACLE_POLICIES", "Algorithm", "Job", "aggregate_iqm", "aggregate_mean", "evaluate_job",
           "execute", "fit_oracle", "make_jobs", "oracle_kwargs", "oracle_model", "probability_of_improvement",
           "run_zero_shot", "stratified_bootstrap", "train_oracle"]
