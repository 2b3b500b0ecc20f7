# The next issue-15 experiment: the paper scenes' preparation with 5 frictionless taps of 0.5 d
# after the rotation-frozen compaction (preparation.compaction_taps, tap_height; docs/physics.md,
# Preparation), for mustard and rice L/d 3.4 alike (one preparation for every sample), at 4.2 rad/s.
# Why: in the paper's cell the frozen compaction leaves the random rice bed 0.0095 looser than its
# sheared packing (0.544 against 0.554, docs/examples/protocol_ensemble_h100) and the torque is a
# deficit; taps densify without turning the grains (small cell: 0.556 at the drive start against
# 0.548 untapped, S 0.038). Does a random start at or above the sheared packing give the paper's
# excess? The runs record drive_start.packing_fraction_bulk, the packing along the run and the torque.
#   splitcell campaign campaigns/protocol_taps.yaml --validate
#   splitcell campaign campaigns/protocol_taps.yaml --workers 2     # one GPU: both runs share it
# Cost (one H100, from protocol_ensemble_h100: mustard ~98 s, rice34 ~181 s with four runs sharing the
# card): the taps add about 0.29 s of simulated time (31k steps at dt 9.3e-6 s), ~15 s per run.
name: protocol_taps
description: mustard and rice L/d 3.4 at 4.2 rad/s with 5 taps of 0.5 d after the frozen compaction (issue 15)
scenes:
  - ../scenes/paper/mustard.yaml
  - ../scenes/paper/rice34.yaml
set:
  outputs.vtk.every: null          # HDF5 only: GPU servers often lack pyvista (splitcell export rebuilds VTK)
  preparation.compaction_taps: 5   # taps after the frozen compaction (frictionless, rotation frozen)
  preparation.tap_height: 0.5      # A = 0.5 d of free flight per tap
seeds: [2]                         # a seed of the ensemble, so the untapped run of the same fill compares
out: ../runs/protocol_taps         # relative to this file
