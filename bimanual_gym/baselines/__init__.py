"""Learning baselines on our tasks (stable-baselines3 RL: :mod:`bimanual_gym.baselines.sb3`)."""
