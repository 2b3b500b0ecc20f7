# The paper's split-bottom experiments (Borzsonyi et al.): every sample at the three rotation
# rates of the bottom plate (Omega = 0.26, 0.52 and 4.2 rad/s) with three fills each; the mustard
# spheres are the torque reference, and every sample subtracts the mustard run of its own rate
# and seed (their measurements.torque_reference: ../mustard names the scene). Meant for GPUs:
#   splitcell campaign campaigns/paper.yaml                     # one worker per GPU (dask-cuda)
#   splitcell campaign campaigns/paper.yaml --scheduler tcp://HOST:8786
#   python campaigns/slurm.py campaigns/paper.yaml              # SLURM through dask-jobqueue
# 7 scenes x 3 rates x 3 seeds = 63 runs; at 0.26 rad/s the strain of 15 takes 16x the time of 4.2 rad/s.
# Every scene has the same preparation block (scenes/paper, docs/physics.md): its ramp is a disc angle
# (0.05 rad), so the rate override keeps the protocol (the ramp takes 2 x 0.05 rad / Omega). The slower
# rates are entries of their own (name X_052, X_026) whose set: scales the output intervals by 4.2 / Omega,
# as scenes/paper/*_052.yaml and *_026.yaml do, so every rate writes the same rows per unit of strain.
name: paper
description: theta_av and S of the paper's samples against L/d and against the rate, with the torque transients
scenes:                        # at 4.2 rad/s, the scenes' own rate and output intervals
  - ../scenes/paper/mustard.yaml
  - ../scenes/paper/rice20.yaml
  - ../scenes/paper/rice34.yaml
  - ../scenes/paper/rice45.yaml
  - ../scenes/paper/glass35.yaml
  - ../scenes/paper/peg33.yaml
  - ../scenes/paper/peg50.yaml
  # at 0.52 rad/s: output intervals scaled by 4.2 / 0.52 (s), the reference at the same rate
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
  # at 0.26 rad/s: output intervals scaled by 4.2 / 0.26 (s), the reference at the same rate
  - scene: ../scenes/paper/mustard.yaml
    set: {name: mustard_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6}
  - scene: ../scenes/paper/rice20.yaml
    set: {name: rice20_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
  - scene: ../scenes/paper/rice34.yaml
    set: {name: rice34_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
  - scene: ../scenes/paper/rice45.yaml
    set: {name: rice45_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
  - scene: ../scenes/paper/glass35.yaml
    set: {name: glass35_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
  - scene: ../scenes/paper/peg33.yaml
    set: {name: peg33_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
  - scene: ../scenes/paper/peg50.yaml
    set: {name: peg50_026, drive.omega: 0.26, outputs.hdf5.series_every: 0.032, measurements.sample_every: 0.064, outputs.checkpoint_every: 1.6, measurements.torque_reference: ../mustard_026}
set:
  outputs.vtk.every: null      # HDF5 only: GPU servers often lack pyvista (splitcell export rebuilds VTK)
seeds: [1, 2, 3]               # fill.seed: three independent fills of each cell
out: ../runs/paper             # relative to this file
