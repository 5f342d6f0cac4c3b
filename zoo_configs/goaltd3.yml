# GoalTD3 (the goal reacher on its own, the goal-conditioned reference), preset `cpu`: the goal
# reacher inside sctd3.yml's cpu presets, same data and steps (sb3_sc.zoo.goal_td3_kwargs;
# tests/test_zoo.py checks that the two files agree). Maze envs only: it needs goal states. The
# `paper` preset is goaltd3_paper.yml. rl_zoo3 format, read by
#   python -m sb3_sc.zoo train --algo goaltd3 --env SC/point_mass_maze-v0 -conf zoo_configs/goaltd3.yml
# and by sb3_sc.zoo.load_preset(env_id, "cpu", algo="goaltd3"). Keys as in sctd3.yml.

SC/point_mass_maze-v0: &maze
  policy: MlpPolicy
  n_timesteps: 30000
  dataset: {steps: 200000, policy: ou}
  batch_size: 256
  learning_rate: 3.0e-4
  tau: 0.01
  gamma: 0.99
  n_step: 1
  goal_mix: [0.2, 0.5, 0.3]
  policy_kwargs: {hidden_dim: 256, branch_dim: 128}

SC/pointmaze-four_rooms-v0: &pointmaze
  <<: *maze
  n_timesteps: 20000

SC/pointmaze-u-v0: *pointmaze

SC/pointmaze-medium-v0: *pointmaze

SC/pointmaze-large-v0: *pointmaze
