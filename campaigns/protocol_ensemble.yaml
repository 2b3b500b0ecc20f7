# The torque-protocol ensemble (issue 15, item 5): mustard spheres and rice L/d 3.4 in the paper's
# cell at Omega = 4.2 rad/s, three fills each, every run under the paper scenes' one preparation
# (isotropic start, settle, rest, ramp). Each rice run subtracts the mustard run of its own seed
# (measurements.torque_reference: ../mustard).
#   splitcell campaign campaigns/protocol_ensemble.yaml --validate
#   splitcell campaign campaigns/protocol_ensemble.yaml --workers 2          # one GPU: two runs share it
#   splitcell ensemble runs/protocol_ensemble/rice34-seed*  --out ensemble_rice34
# Cost (docs/examples/protocol_h200, one H200): mustard ~1 min, rice34 ~2 min per run.
name: protocol_ensemble
description: mustard and rice L/d 3.4 at 4.2 rad/s, three fills each, the torque and orientation transients from the isotropic start (issue 15)
scenes:
  - ../scenes/paper/mustard.yaml
  - ../scenes/paper/rice34.yaml
set:
  outputs.vtk.every: null          # HDF5 only: GPU servers often lack pyvista (splitcell export rebuilds VTK)
seeds: [1, 2, 3]                   # fill.seed: three independent fills of each cell
out: ../runs/protocol_ensemble     # relative to this file
