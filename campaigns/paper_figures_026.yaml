# Optional third rate of the paper's figure set (issue 18): Omega = 0.26 rad/s, the paper's slowest,
# for the mustard reference and the rice samples only (the rate-independence figure of the paper's
# Fig. 2 is for rice). Same out: folder as campaigns/paper_figures.yaml, so one
#   splitcell paper runs/paper_figures --out docs/paper
# reads both. 4 scenes x 1 rate x 3 seeds = 12 runs; at 0.26 rad/s a strain takes 16x the steps of
# 4.2 rad/s (~10-20 min per run on one H100).
name: paper_figures_026
description: the paper's slowest rate (0.26 rad/s) for mustard and rice, optional part of the figure set (issue 18)
scenes:                            # output intervals scaled by 4.2 / 0.26 (s), as scenes/paper/*_026.yaml; the reference at the same rate
  - scene: ../scenes/paper/mustard.yaml
    set: {name: mustard_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6}
  - scene: ../scenes/paper/rice20.yaml
    set: {name: rice20_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
  - scene: ../scenes/paper/rice34.yaml
    set: {name: rice34_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
  - scene: ../scenes/paper/rice45.yaml
    set: {name: rice45_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
set:
  outputs.vtk.every: null
seeds: [1, 2, 3]
out: ../runs/paper_figures
