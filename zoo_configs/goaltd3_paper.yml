# GoalTD3, preset `paper`: the goal reacher inside sctd3_paper.yml's presets (tests/test_zoo.py
# checks that the two files agree). Maze envs only. The default preset, `cpu`, is goaltd3.yml.

SC/point_mass_maze-v0: &maze
  policy: MlpPolicy
  n_timesteps: 1000000
  dataset: {steps: 10000000, policy: ou}
  batch_size: 1024
  learning_rate: 1.0e-4
  tau: 0.01
  gamma: 0.99
  n_step: 1
  goal_mix: [0.5, 0.0, 0.5]
  policy_kwargs: {hidden_dim: 1024, branch_dim: 512}

SC/pointmaze-four_rooms-v0: &pointmaze
  <<: *maze
  dataset: {steps: 1000000, policy: ou}

SC/pointmaze-u-v0: *pointmaze

SC/pointmaze-medium-v0: *pointmaze

SC/pointmaze-large-v0: *pointmaze
