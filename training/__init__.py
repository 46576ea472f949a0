"""Residual reinforcement learning on top of the expert (stable-baselines3). Not built yet."""
