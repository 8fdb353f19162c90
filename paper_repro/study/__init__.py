"""The study (layer 6, above the shared tools ``argtypes`` and ``plotting``): the claims registry
and its rules (``claims``, ``verdicts``), the scales (``scales``), the sweep (``runner``), the runs
of one invocation (``context``), measures, endpoints, comparisons and pooling, the reproduction
plan (``artefacts``, ``plan``) and ``check``. Above it: the document generator
(:mod:`paper_repro.report`) and the ``reproduce`` command (:mod:`paper_repro.reproduce`).
"""
