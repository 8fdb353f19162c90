"""What every layer shares (layer 0, imports nothing of the package): the run's configuration
(``config``), RL Zoo's tuned DQN table (``zoo``), JSON-safe values (``jsonsafe``), the
repository's paths (``paths``).
"""
