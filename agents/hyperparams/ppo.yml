# PPO hyper-parameters, rl-baselines3-zoo layout (keys are env ids).
# `vllsa train --algo ppo --env ID` reads the entry of ID; with rl-zoo3:
#   python -m rl_zoo3.train --algo ppo --gym-packages vllsa_gym --env vllsa_gym/InPlaceHop-v0 \
#       --conf-file agents/hyperparams/ppo.yml --env-kwargs action_mode:"'binary'"
# Env keyword arguments (action_mode, reward weights) are not hyper-parameters in the zoo's
# layout: `vllsa train` takes them from --action-mode and --env-kwarg NAME=VALUE (the zoo from
# --env-kwargs), and records them in the run's card.
# Budget: a 2-core machine, ~70-150 env steps/s per core, so 5e4 steps is ~10 min.
vllsa_gym/InPlaceHop-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"

vllsa_gym/BoomHop-v0:
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.01
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"

# The monopod's stiffness action (Box(1, 13) k_l [m·g/l_o]).  A Gaussian policy's mean starts near 0,
# i.e. k_l clipped to 1, where the Raibert controller falls at once; gSDE with squash_output puts
# the action through tanh and the box (mean 0 -> k_l = 7) and explores smoothly in the state: the
# controller falls under white stiffness noise of ±1 m·g/l_o per 20 ms step (docs/monopod.md).
# Env kwargs of the agents in docs/monopod.md ("RL against the optimum"): target_speed, alive_reward=5
# (the controller's CoT of 3-6 costs more per unit time than alive_reward=1 pays: falling would pay),
# w_speed=50 (per unit time the return is alive − CoT·v − w_speed·(v − v*)², best at
# v − v* = −CoT/(2·w_speed): with w_speed = 1 the agents hopped 20-50 % slower than v*).
vllsa_gym/MonopodHop-v0:
  n_envs: 1
  n_timesteps: !!float 3e4
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  use_sde: True
  sde_sample_freq: 50
  policy_kwargs: "dict(log_std_init=-3, ortho_init=False, squash_output=True, net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"
