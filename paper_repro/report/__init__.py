"""The document generator: every number REPRODUCE.md, README.md and ``docs/`` show comes from a
committed file through one of these modules (nothing here trains or reads stored runs).

- :mod:`~paper_repro.report.blocks`: the generated blocks (``<!-- BEGIN GENERATED name -->``),
  :func:`regenerate` and ``python -m paper_repro report``;
- :mod:`~paper_repro.report.format`: what the blocks share (reading the committed files, numbers,
  intervals, machines and revisions as the documents write them);
- :mod:`~paper_repro.report.answer`, :mod:`~paper_repro.report.runs`,
  :mod:`~paper_repro.report.speed`, :mod:`~paper_repro.report.beyond`,
  :mod:`~paper_repro.report.figures`: the blocks, by what they tell;
- :mod:`~paper_repro.report.tables`: the console lines of a measurement and the markdown verdict
  table of a summary.
"""
