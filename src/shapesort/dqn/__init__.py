"""The Double DQN's parts, which know nothing of the env: the Q-networks, the update with a
hand-derived backward pass, the replay buffer with its n-step collector, and prioritized replay.
"""
