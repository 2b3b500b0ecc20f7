# Optional third rate of the paper's figure set (issue 18): Omega = 0.26 rad/s, the paper's slowest,
# for the mustard reference and the rice samples only (the rate-independence figure of the paper's
# Fig. 2 is for rice). Same out: folder as campaigns/paper_figures.yaml, so one
#   splitcell paper runs/paper_figures --out docs/paper
# reads both. 4 scenes x 1 rate x 3 seeds = 12 runs; at 0.26 rad/s a strain takes 16x the steps of
# 4.2 rad/s (~10-20 min per run on one H100).
name: paper_figures_026
description: the paper's slowest rate (0.26 rad/s) for mustard and rice, optional part of the figure set (issue 18)
scenes:
  - ../scenes/paper/mustard.yaml
  - ../scenes/paper/rice20.yaml
  - ../scenes/paper/rice34.yaml
  - ../scenes/paper/rice45.yaml
set:
  outputs.vtk.every: null
grid:
  drive.omega: [0.26]
seeds: [1, 2, 3]
out: ../runs/paper_figures
