"""Soft Actor-Critic's parts, which know nothing of the env: the squashed Gaussian actor, the
twin critics, and the update with automatic entropy tuning (Haarnoja et al., 2018)."""
