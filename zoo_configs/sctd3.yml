# SCTD3 hyperparameters, rl-zoo style: env id -> preset -> arguments.
# `paper`: Table 1 of the paper (with Touati et al. 2023's architecture). `cpu`: small enough for
# 2 CPU cores (make demo). `n_timesteps` = gradient steps; `dataset` = how to collect the data.
# Everything else is passed to SCTD3 (policy_kwargs to SCTD3Policy).

SC/point_mass_maze-v0:
  paper: &maze_paper
    n_timesteps: 1000000
    dataset: {steps: 10000000, policy: ou}
    n_clusters: 100
    latent_dim: 50
    batch_size: 1024
    learning_rate: 1.0e-4
    gamma: 0.99
    tau: 0.01
    mix_ratio: 0.5
    kmeans_alpha: 0.1
    policy_noise: 0.2
    noise_clip: 0.3
    policy_kwargs: {hidden_dim: 1024, feature_dim: 512, encoder_hidden_dim: 512}
  cpu:
    <<: *maze_paper
    n_timesteps: 30000
    dataset: {steps: 200000, policy: ou}
    batch_size: 256
    goal_mix: [0.2, 0.5, 0.3]
    learning_rate: 3.0e-4
    policy_kwargs: {hidden_dim: 256, feature_dim: 128, encoder_hidden_dim: 256}

SC/walker-v0:
  paper: &dmc_paper
    n_timesteps: 1000000
    dataset: {steps: 5000000, policy: random}
    n_clusters: 50
    latent_dim: 50
    batch_size: 1024
    learning_rate: 1.0e-4
    gamma: 0.98
    tau: 0.01
    mix_ratio: 0.5
    kmeans_alpha: 0.1
    policy_noise: 0.2
    noise_clip: 0.3
    policy_kwargs: {hidden_dim: 1024, feature_dim: 512, encoder_hidden_dim: 512}
  cpu: &dmc_cpu
    <<: *dmc_paper
    n_timesteps: 20000
    dataset: {steps: 100000, policy: ou}
    batch_size: 256
    learning_rate: 3.0e-4
    policy_kwargs: {hidden_dim: 256, feature_dim: 128, encoder_hidden_dim: 256}

SC/cheetah-v0:
  paper: *dmc_paper
  cpu: *dmc_cpu

SC/quadruped-v0:
  paper: *dmc_paper
  cpu: *dmc_cpu

SC/pointmaze-four_rooms-v0:
  paper: &pm_paper
    <<: *maze_paper
    dataset: {steps: 1000000, policy: ou}
  cpu: &pm_cpu
    <<: *maze_paper
    n_timesteps: 20000
    dataset: {steps: 200000, policy: ou}
    n_clusters: 50
    batch_size: 256
    goal_mix: [0.2, 0.5, 0.3]
    learning_rate: 3.0e-4
    policy_kwargs: {hidden_dim: 256, feature_dim: 128, encoder_hidden_dim: 256}

SC/pointmaze-u-v0:
  paper: *pm_paper
  cpu: *pm_cpu

SC/pointmaze-medium-v0:
  paper: *pm_paper
  cpu: *pm_cpu

SC/pointmaze-large-v0:
  paper: *pm_paper
  cpu: *pm_cpu
