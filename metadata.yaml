# ReScience C-style metadata of this replication (https://rescience.github.io/).
# The outcome is REPRODUCE.md's first screen; this file says where things are.
title: "[Re] Effective Lazy Training Method for Deep Q-Network in Obstacle Avoidance and Path Planning"
type: replication
language: Python
domain: deep reinforcement learning
keywords: [DQN, lazy learning, repetition removal, path planning, reproducibility]
authors:
  - name: the paper_repro contributors
code:
  license: MIT
  citation: CITATION.cff
  readme: README.md
  outcome: REPRODUCE.md
  appendix: docs/artifact.md
  data: data/MANIFEST.sha256
replication:
  # the article reproduced; its copy here (../shared/paper/paper.txt) carries no author list or DOI
  title: "Effective Lazy Training Method for Deep Q-Network in Obstacle Avoidance and Path Planning"
  authors: unknown (fill in before archiving)
  doi: unknown
  outcome: >-
    partial: read per maze in REPRODUCE.md. On the paper's fixed 300-episode schedule the compute
    savings of lazy learning and of both ideas combined are about the paper's, with a loss of
    success on the small maze; followed to equal compute the savings are smaller, and removing
    repetitions changes nothing measurable.
