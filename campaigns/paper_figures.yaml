# The paper's figure set (issue 18) in the full split-bottom cell: the seven samples of scenes/paper
# (mustard spheres, rice L/d 2.0, 3.4, 4.5, glass cylinders L/d 3.5, pegs L/d 3.3, 5.0) at the paper's
# fastest and middle rotation rates, Omega = 4.2 and 0.52 rad/s, three fills each. The mustard
# spheres are the torque reference: every elongated sample subtracts the mustard run of its own rate
# and seed (measurements.torque_reference: ../mustard names the scene; docs/campaigns.md).
# The paper's slowest rate (0.26 rad/s) is optional: campaigns/paper_figures_026.yaml, same out: folder.
#   splitcell campaign campaigns/paper_figures.yaml --validate   # every combination checked (CPU)
#   splitcell campaign campaigns/paper_figures.yaml              # the runs (GPU: one worker per GPU)
#   splitcell paper runs/paper_figures --out docs/paper          # the figure set and the claims table
# 7 scenes x 2 rates x 3 seeds = 42 runs. Every scene starts from isotropic orientations (their
# preparation block), so each run also gives the orientation transient and the torque transient.
# The 0.52 rad/s runs are entries of their own (name X_052): their output intervals are 4.2/0.52 = 8.08x
# those at 4.2 rad/s, as in scenes/paper/*_052.yaml, so that rows and samples per unit of strain (and
# the host time and file size per run) match; a grid over drive.omega would keep the 4.2 rad/s intervals
# and write 8x the rows and samples at 0.52 rad/s.
# Cost (docs/examples/slow_h100, one H100): strain 15 at 4.2 rad/s ~1.5-2.5 min per run, at 0.52 rad/s
# ~4-10 min per run (the 0.52 rad/s run takes ~8x the steps per unit strain).
name: paper_figures
description: theta_av, S, D against the rate and L/d, orientation and torque transients from the random start (issue 18)
scenes:                            # at 4.2 rad/s, the scenes' own rate and output intervals
  - ../scenes/paper/mustard.yaml
  - ../scenes/paper/rice20.yaml
  - ../scenes/paper/rice34.yaml
  - ../scenes/paper/rice45.yaml
  - ../scenes/paper/glass35.yaml   # the glass cylinders, L/d 3.5 (the orientation transient sample of the paper's Fig. 4)
  - ../scenes/paper/peg33.yaml
  - ../scenes/paper/peg50.yaml
  # at 0.52 rad/s: the same scenes, output intervals scaled by 4.2 / 0.52 (s), the reference at the same rate
  - scene: ../scenes/paper/mustard.yaml
    set: {name: mustard_052, drive.omega: 0.52, outputs.hdf5.series_every: 0.016, measurements.sample_every: 0.032, outputs.checkpoint_every: 0.8}
  - scene: ../scenes/paper/rice20.yaml
    set: {name: rice20_052, drive.omega: 0.52, outputs.hdf5.series_every: 0.016, measurements.sample_every: 0.032, outputs.checkpoint_every: 0.8, measurements.torque_reference: ../mustard_052}
  - scene: ../scenes/paper/rice34.yaml
    set: {name: rice34_052, drive.omega: 0.52, outputs.hdf5.series_every: 0.016, measurements.sample_every: 0.032, outputs.checkpoint_every: 0.8, measurements.torque_reference: ../mustard_052}
  - scene: ../scenes/paper/rice45.yaml
    set: {name: rice45_052, drive.omega: 0.52, outputs.hdf5.series_every: 0.016, measurements.sample_every: 0.032, outputs.checkpoint_every: 0.8, measurements.torque_reference: ../mustard_052}
  - scene: ../scenes/paper/glass35.yaml
    set: {name: glass35_052, drive.omega: 0.52, outputs.hdf5.series_every: 0.016, measurements.sample_every: 0.032, outputs.checkpoint_every: 0.8, measurements.torque_reference: ../mustard_052}
  - scene: ../scenes/paper/peg33.yaml
    set: {name: peg33_052, drive.omega: 0.52, outputs.hdf5.series_every: 0.016, measurements.sample_every: 0.032, outputs.checkpoint_every: 0.8, measurements.torque_reference: ../mustard_052}
  - scene: ../scenes/paper/peg50.yaml
    set: {name: peg50_052, drive.omega: 0.52, outputs.hdf5.series_every: 0.016, measurements.sample_every: 0.032, outputs.checkpoint_every: 0.8, measurements.torque_reference: ../mustard_052}
set:
  outputs.vtk.every: null          # HDF5 only: GPU servers often lack pyvista (splitcell export rebuilds VTK)
seeds: [1, 2, 3]                   # fill.seed: three independent fills of each cell at each rate
out: ../runs/paper_figures         # relative to this file
