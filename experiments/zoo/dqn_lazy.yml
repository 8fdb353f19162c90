# RL Zoo hyperparameters for DQN on Algorithm 1's lazy schedule (paper_repro.integrations.sb3.LazyTrainFreq).
# Each entry is rl_zoo3 2.9.2's tuned hyperparams/dqn.yml entry, unchanged, plus the callback.
# The callback replaces train_freq / gradient_steps with one gradient step every c1 env steps
# while the loss is above T, every c2 at or below (c1 = the zoo's env steps per gradient step,
# c2 = 3 c1: register A40), and copies the target every P gradient steps, P translated from the
# zoo's own train_freq, gradient_steps and target_update_interval (register A52): CartPole-v1 128,
# Acrobot-v1 250, MountainCar-v0 300.
#
#   PYTHONPATH=. python -m rl_zoo3.train --algo dqn --env CartPole-v1 \
#       -conf experiments/zoo/dqn_lazy.yml -f logs/ --seed 0
#
# threshold is in units of SB3's Huber train/loss; see each entry for where its value comes from.

CartPole-v1:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  learning_rate: !!float 2.3e-3
  batch_size: 64
  buffer_size: 100000
  learning_starts: 1000
  gamma: 0.99
  target_update_interval: 10
  train_freq: 256
  gradient_steps: 128
  exploration_fraction: 0.16
  exploration_final_eps: 0.04
  policy_kwargs: "dict(net_arch=[256, 256])"
  callback:
    # T = the median Huber loss of a T = 0 pilot (50k env steps, seed 0: median 0.145). With it,
    # seed 0: 12,447 updates (51 % of T = 0's 24,500), final greedy return 153.8 (10 episodes);
    # T = 0: 500.0. One seed each, not a comparison.
    - paper_repro.integrations.sb3.LazyTrainFreq:
        threshold: 0.145
        c1: 2
        c2: 6

Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_rate: !!float 6.3e-4
  batch_size: 128
  buffer_size: 50000
  learning_starts: 0
  gamma: 0.99
  target_update_interval: 250
  train_freq: 4
  gradient_steps: -1
  exploration_fraction: 0.12
  exploration_final_eps: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"
  callback:
    - paper_repro.integrations.sb3.LazyTrainFreq:
        threshold: 0.0  # NOT calibrated: T = 0 keeps every update on the C1 side; set T from a pilot
        c1: 1
        c2: 3

MountainCar-v0:
  n_timesteps: !!float 1.2e5
  policy: 'MlpPolicy'
  learning_rate: !!float 4e-3
  batch_size: 128
  buffer_size: 10000
  learning_starts: 1000
  gamma: 0.98
  target_update_interval: 600
  train_freq: 16
  gradient_steps: 8
  exploration_fraction: 0.2
  exploration_final_eps: 0.07
  policy_kwargs: "dict(net_arch=[256, 256])"
  callback:
    - paper_repro.integrations.sb3.LazyTrainFreq:
        threshold: 0.0  # NOT calibrated: T = 0 keeps every update on the C1 side; set T from a pilot
        c1: 2
        c2: 6
