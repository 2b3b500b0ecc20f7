# Issue 15 probe (CPU, about 2.5 min on one core): 740 rice clumps (L/d 3.4, d = 4 mm), D_p 16 d, D_c 24 d, H 5 d,
# the paper scenes' preparation block; packing and order after the compaction, at the drive start, steady.
# Variants measured (docs/physics.md, Preparation): preparation.compaction_rotation: free (jams at the split: add
# run.guard.max_overlap to see how far), compaction_taps: 5, orientation: poured. E 2e7 Pa (at 1e7, in a cell of 333 clumps, a rod tip was
# squeezed to 0.1 d at the disc edge). Torque and packing along the run: run.h5 series and measure/fields.
name: i15_small
device: cpu
geometry:
  container_diameter: 0.096
  disc_diameter: 0.064
  fill_height: 0.020
  wall_segments: 64
  ring_roughness: glued
  glued_packing: hexagonal
material:
  density: 1450.0
  youngs_modulus: 2.0e7
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: rice
  diameter: 0.004
  aspect_ratio: 3.4
fill:
  seed: 3
  packing_fraction: 0.58
preparation:
  orientation: isotropic
  insert_packing_fraction: 0.15
  settle_energy: 1.0e-4
  settle_max_time: 0.3
  rest: 0.02
  ramp_angle: 0.05
  isotropy_tolerance: null
drive:
  omega: 4.0
run:
  duration:
    strain: 3.0
  dt_fraction: 0.1
outputs:
  vtk:
    every: null
  hdf5:
    series_every: 0.002
  checkpoint_every: 1.0
  png: false
measurements:
  shear_zone: true
  order: true
  torque_transient: true
  sample_every: 0.004
