# The torque protocol at the paper's middle rate (issue 15, item 3): mustard spheres and rice
# L/d 3.4 at Omega = 0.52 rad/s, where the spin-up torque (which scales with Omega^2) is 65x
# smaller than at 4.2 rad/s. Same cell, fills and preparation as scenes/paper; the rice run
# subtracts the mustard run of its seed (measurements.torque_reference: ../mustard_052).
# Strain 8 instead of the scenes' 15 so that the pair fits one GPU call (the torque transient
# and the orientation transient are over by a local strain of about 4: docs/examples/protocol_h200).
#   splitcell campaign campaigns/protocol_052.yaml --validate
#   splitcell campaign campaigns/protocol_052.yaml
# Cost (docs/examples/slow_h100, one H100): mustard_052 ~2 min, rice34_052 ~5 min at strain 8.
name: protocol_052
description: mustard and rice L/d 3.4 at 0.52 rad/s under the paper scenes' preparation, strain 8 (issue 15)
scenes:
  - ../scenes/paper/mustard_052.yaml
  - ../scenes/paper/rice34_052.yaml
set:
  outputs.vtk.every: null          # HDF5 only: GPU servers often lack pyvista (splitcell export rebuilds VTK)
  run.duration.strain: 8.0         # nominal strain; steady window the second half (4-8)
seeds: [1]
out: ../runs/protocol_052          # relative to this file
