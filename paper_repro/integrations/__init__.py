"""Lazy learning inside other libraries: :mod:`paper_repro.integrations.sb3` puts Algorithm 1's
schedule into Stable-Baselines3's own DQN loop (a callback, a ``DQN`` subclass, SB3's maze
baseline). Imports its library only when used."""
