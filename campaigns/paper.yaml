# The paper's split-bottom experiments (Borzsonyi et al.): every sample at the three rotation
# rates of the bottom plate (Omega = 0.26, 0.52 and 4.2 rad/s) with three fills each; the mustard
# spheres are the torque reference, and every sample subtracts the mustard run of its own rate
# and seed (their measurements.torque_reference: ../mustard names the scene). Meant for GPUs:
#   splitcell campaign campaigns/paper.yaml                     # one worker per GPU (dask-cuda)
#   splitcell campaign campaigns/paper.yaml --scheduler tcp://HOST:8786
#   python campaigns/slurm.py campaigns/paper.yaml              # SLURM through dask-jobqueue
# 7 scenes x 3 rates x 3 seeds = 63 runs; at 0.26 rad/s the strain of 15 takes 16x the time of 4.2 rad/s.
# Every scene has the same preparation block (scenes/paper, docs/physics.md): its ramp is a disc angle
# (0.05 rad), so the rate override keeps the protocol (the ramp takes 2 x 0.05 rad / Omega). The output
# intervals are not scaled by the rate here (0.26 rad/s writes 16x the rows per unit of strain); the
# single-rate scenes scenes/paper/*_052.yaml and *_026.yaml scale them.
name: paper
description: theta_av and S of the paper's samples against L/d and against the rate, with the torque transients
scenes:
  - ../scenes/paper/mustard.yaml
  - ../scenes/paper/rice20.yaml
  - ../scenes/paper/rice34.yaml
  - ../scenes/paper/rice45.yaml
  - ../scenes/paper/glass35.yaml
  - ../scenes/paper/peg33.yaml
  - ../scenes/paper/peg50.yaml
set:
  outputs.vtk.every: null      # HDF5 only: GPU servers often lack pyvista (splitcell export rebuilds VTK)
grid:
  drive.omega: [0.26, 0.52, 4.2]   # rad/s, the paper's rates
seeds: [1, 2, 3]               # fill.seed: three independent fills of each cell
out: ../runs/paper             # relative to this file
