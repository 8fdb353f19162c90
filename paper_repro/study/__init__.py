"""The study (layer 6, above the shared tools ``argtypes`` and ``plotting``): the claims registry
and its rules (``claims``, ``verdicts``), the scales (``scales``), the sweep (``runner``), the runs
of one invocation (``context``), measures, endpoints, comparisons and pooling, the reproduction
(``artefacts``, ``reproduce``), the report (``report``, ``report_blocks``) and ``check``.
"""
