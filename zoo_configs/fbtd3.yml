# FBTD3 (Touati et al. 2023), preset `cpu`: sized as sctd3.yml's cpu presets (same data, batch,
# widths and learning rate) so that the two compare on 2 CPU cores. The `paper` preset is
# fbtd3_paper.yml. rl_zoo3 format (env id -> hyperparameters), read by
#   python -m sb3_sc.zoo train --algo fbtd3 --env SC/point_mass_maze-v0 -conf zoo_configs/fbtd3.yml
# and by sb3_sc.zoo.load_preset(env_id, "cpu", algo="fbtd3"). n_timesteps, dataset and policy as in
# sctd3.yml; everything else is passed to FBTD3 (policy_kwargs to FBTD3Policy).

SC/point_mass_maze-v0:
  policy: MlpPolicy
  n_timesteps: 30000
  dataset: {steps: 200000, policy: ou}
  z_dim: 100
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.99
  tau: 0.01
  mix_ratio: 0.5
  ortho_coef: 1.0
  target_policy_noise: 0.2
  target_noise_clip: 0.3
  policy_kwargs: {hidden_dim: 256, branch_dim: 128, backward_hidden_dim: 256, backward_lr_coef: 1.0}

SC/walker-v0: &dmc
  policy: MlpPolicy
  n_timesteps: 20000
  dataset: {steps: 200000, policy: rnd}
  z_dim: 50
  batch_size: 256
  learning_rate: 3.0e-4
  gamma: 0.98
  tau: 0.01
  mix_ratio: 0.5
  ortho_coef: 1.0
  target_policy_noise: 0.2
  target_noise_clip: 0.3
  policy_kwargs: {hidden_dim: 256, branch_dim: 128, backward_hidden_dim: 256, backward_lr_coef: 1.0}

# 200k RND transitions leave the cheetah's oracle below a random policy on every task (results/oracle_sizing/oracle_sizing.md);
# 1M lift it far above (walk 484 against random's 17, 20k gradient steps)
SC/cheetah-v0:
  <<: *dmc
  dataset: {steps: 1000000, policy: rnd}

# quadruped: 1M RND and 40k gradient steps, as sctd3.yml's (where the oracle reaches 2x random)
SC/quadruped-v0:
  <<: *dmc
  n_timesteps: 40000
  dataset: {steps: 1000000, policy: rnd}
