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
    partial, read per maze in REPRODUCE.md: on the paper's fixed 300-episode schedule lazy learning
    and both ideas combined cut the compute on every maze, with a loss of success on the small maze
    (the only one where a loss could show); followed to equal compute the saving is definite only
    when an update is expensive, the success is not lost, and the adaptive schedule is not told
    apart from a fixed one at its own rate; removing repetitions changes nothing measurable.
