# Issue 19: a small isotropic rice cell for the compaction-time-step test (tests/test_compaction_rotation.py) and
# benchmarks/i19_compaction_dt.py --compaction-only: benchmarks/scenes/i15_small.yaml at about a quarter of its
# clumps (D_p 10 d, D_c 16 d, H 4 d) and the paper scenes' E = 5 MPa (dt twice i15_small's).
name: rice_iso_small
device: cpu
geometry:
  container_diameter: 0.064
  disc_diameter: 0.040
  fill_height: 0.016
  wall_segments: 48
  ring_roughness: glued
  glued_packing: hexagonal
material:
  density: 1450.0
  youngs_modulus: 5.0e6
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: rice
  diameter: 0.004
  aspect_ratio: 3.4
fill:
  seed: 1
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
    time: 0.002
  dt_fraction: 0.1
outputs:
  vtk:
    every: null
  hdf5:
    series_every: 0.002
  checkpoint_every: 1.0
  png: false
