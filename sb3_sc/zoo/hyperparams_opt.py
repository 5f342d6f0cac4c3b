"""Optuna samplers of our algorithms' hyperparameters, in rl_zoo3's form (``rl_zoo3/hyperparams_opt.py``).

Each ``sample_<algo>_params(trial, n_actions, n_envs, additional_args)`` suggests the trial's raw
parameters and returns them converted (``convert_<algo>_params``) into constructor arguments;
:func:`sb3_sc.zoo.launcher.register` adds both to rl_zoo3's ``HYPERPARAMS_SAMPLER`` and
``HYPERPARAMS_CONVERTER`` (the converter turns a stored trial back into arguments: ``--trial-id``).
"""

from __future__ import annotations

from typing import Any

import optuna

# width of the networks: SCTD3Policy's hidden_dim, branch_dim (the preprocessor) and encoder_hidden_dim
SCTD3_NETS = {
    "small": {"hidden_dim": 256, "branch_dim": 128, "encoder_hidden_dim": 256},  # the cpu presets
    "medium": {"hidden_dim": 512, "branch_dim": 256, "encoder_hidden_dim": 512},
    "paper": {"hidden_dim": 1024, "branch_dim": 512, "encoder_hidden_dim": 512},  # Table 1
}


def convert_sctd3_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """SCTD3 arguments from a trial's raw parameters (``net`` names a width of :data:`SCTD3_NETS`)."""
    hyperparams = dict(sampled_params)
    hyperparams["policy_kwargs"] = dict(SCTD3_NETS[hyperparams.pop("net")])
    hyperparams["clustering_kwargs"] = {"alpha": hyperparams.pop("kmeans_alpha")}
    return hyperparams


def sample_sctd3_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """SCTD3's own hyperparameters around Table 1 of the paper: learning rate, batch, number of
    clusters d, encoder latent size, task mix ratio, K-Means smoothing, Polyak tau and network width.
    The objective (the mean zero-shot return over the env's tasks) is the experiment manager's."""
    return convert_sctd3_params({
        "learning_rate": trial.suggest_float("learning_rate", 3e-5, 1e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [256, 512, 1024]),
        "n_clusters": trial.suggest_categorical("n_clusters", [25, 50, 100, 200]),
        "latent_dim": trial.suggest_categorical("latent_dim", [25, 50, 100]),
        "mix_ratio": trial.suggest_float("mix_ratio", 0.0, 1.0),
        "kmeans_alpha": trial.suggest_float("kmeans_alpha", 0.01, 0.5, log=True),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "net": trial.suggest_categorical("net", list(SCTD3_NETS)),
    })


HYPERPARAMS_SAMPLER = {"sctd3": sample_sctd3_params}
HYPERPARAMS_CONVERTER = {"sctd3": convert_sctd3_params}
