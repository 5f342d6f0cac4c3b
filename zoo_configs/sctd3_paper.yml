# SCTD3, preset `paper`: Table 1 of the paper (with Touati et al. 2023's architecture). The default
# preset, `cpu`, is sctd3.yml. rl_zoo3 format: env id -> hyperparameters, read by
#   python -m sb3_sc.zoo train --algo sctd3 --env SC/walker-v0 -conf zoo_configs/sctd3_paper.yml
# and by sb3_sc.zoo.load_preset(env_id, "paper"). Keys as in sctd3.yml.

SC/point_mass_maze-v0: &maze
  policy: MlpPolicy
  n_timesteps: 1000000
  dataset: {steps: 10000000, policy: ou}
  n_clusters: 100
  latent_dim: 50
  batch_size: 1024
  learning_rate: 1.0e-4
  gamma: 0.99
  tau: 0.01
  mix_ratio: 0.5
  goal_reacher_kwargs: {goal_mix: [0.5, 0.0, 0.5]}
  clustering_kwargs: {alpha: 0.1}
  target_policy_noise: 0.2
  target_noise_clip: 0.3
  policy_kwargs: {hidden_dim: 1024, branch_dim: 512, encoder_hidden_dim: 512}

SC/walker-v0: &dmc
  <<: *maze
  dataset: {steps: 5000000, policy: random}
  n_clusters: 50
  gamma: 0.98

SC/cheetah-v0: *dmc

SC/quadruped-v0: *dmc

SC/pointmaze-four_rooms-v0: &pointmaze
  <<: *maze
  dataset: {steps: 1000000, policy: ou}

SC/pointmaze-u-v0: *pointmaze

SC/pointmaze-medium-v0: *pointmaze

SC/pointmaze-large-v0: *pointmaze
