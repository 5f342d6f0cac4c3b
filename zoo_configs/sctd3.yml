# SCTD3, preset `cpu`: small enough to train on 2 CPU cores in minutes (make demo). Table 1 of the
# paper is the `paper` preset, sctd3_paper.yml. rl_zoo3 format: env id -> hyperparameters, read by
#   python -m sb3_sc.zoo train --algo sctd3 --env SC/point_mass_maze-v0 -conf zoo_configs/sctd3.yml
# and by sb3_sc.zoo.load_preset(env_id, "cpu") (sb3-sc train --preset cpu, the experiment runner).
# n_timesteps: gradient steps (offline, one zoo timestep is one gradient step). dataset: a dataset
# folder, or {steps, policy}: collected (seed 0) on first use. policy: for the zoo (load_preset
# leaves it out). oracle_policy: the networks of the experiment runner's oracle (SB3 TD3 on the true
# reward): MlpPolicy (SB3's, the default) or URLBTD3Policy (URLB's). Everything else is passed to
# SCTD3 (policy_kwargs to SCTD3Policy).

SC/point_mass_maze-v0: &maze
  policy: MlpPolicy
  n_timesteps: 30000
  dataset: {steps: 200000, policy: ou}
  n_clusters: 100
  latent_dim: 50
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.99
  tau: 0.01
  mix_ratio: 0.5
  goal_reacher_kwargs: {goal_mix: [0.2, 0.5, 0.3]}
  clustering_kwargs: {alpha: 0.1}
  target_policy_noise: 0.2
  target_noise_clip: 0.3
  policy_kwargs: {hidden_dim: 256, branch_dim: 128, encoder_hidden_dim: 256}

SC/walker-v0: &dmc
  policy: MlpPolicy
  n_timesteps: 20000
  dataset: {steps: 200000, policy: rnd}
  n_clusters: 50
  latent_dim: 50
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.98
  tau: 0.01
  mix_ratio: 0.5
  goal_reacher_kwargs: {goal_mix: [0.5, 0.0, 0.5]}
  clustering_kwargs: {alpha: 0.1}
  target_policy_noise: 0.2
  target_noise_clip: 0.3
  policy_kwargs: {hidden_dim: 256, branch_dim: 128, encoder_hidden_dim: 256}

# 200k RND transitions leave the cheetah's oracle below a random policy on every task (results/oracle_sizing/oracle_sizing.md);
# 1M lift it far above (walk 484 against random's 17, 20k gradient steps)
SC/cheetah-v0:
  <<: *dmc
  dataset: {steps: 1000000, policy: rnd}

# quadruped: a random policy already stands (404), and SB3's ReLU oracle fell below it on walk (33 against
# 157) at 1M / 20k; URLB's networks and 40k steps give 2x random on every task (results/oracle_sizing/oracle_sizing.md)
SC/quadruped-v0:
  <<: *dmc
  n_timesteps: 40000
  dataset: {steps: 1000000, policy: rnd}
  oracle_policy: URLBTD3Policy

SC/pointmaze-four_rooms-v0: &pointmaze
  <<: *maze
  n_timesteps: 20000
  n_clusters: 50

SC/pointmaze-u-v0: *pointmaze

SC/pointmaze-medium-v0: *pointmaze

SC/pointmaze-large-v0: *pointmaze
