"""What every layer shares (layer 0, imports nothing of the package): the run's configuration
(``config``), JSON-safe values (``jsonsafe``), the repository's paths (``paths``).
"""
