"""What both learners use (as Stable-Baselines3's ``common/``): the replay buffer and the input features."""
