# FBTD3, preset `paper`: Touati et al. (2023) as controllable_agent runs them offline (lr 1e-4 for F,
# B and the actor, tau 0.01, batch 1024, d 50 (100 for the maze), hidden 1024, preprocessing
# features 512, B hidden 512, ortho_coef 1, mix_ratio 0.5, 1M gradient steps; gamma 0.99 for the
# maze, 0.98 for DMC as in the SC paper and HILP). The default preset, `cpu`, is fbtd3.yml; keys as there.

SC/point_mass_maze-v0: &maze
  policy: MlpPolicy
  n_timesteps: 1000000
  dataset: {steps: 10000000, policy: ou}
  z_dim: 100
  batch_size: 1024
  learning_rate: 1.0e-4
  gamma: 0.99
  tau: 0.01
  mix_ratio: 0.5
  ortho_coef: 1.0
  target_policy_noise: 0.2
  target_noise_clip: 0.3
  policy_kwargs: {hidden_dim: 1024, branch_dim: 512, backward_hidden_dim: 512, backward_lr_coef: 1.0}

SC/walker-v0: &dmc
  <<: *maze
  dataset: {steps: 5000000, policy: random}
  z_dim: 50
  gamma: 0.98

SC/cheetah-v0: *dmc

SC/quadruped-v0: *dmc
