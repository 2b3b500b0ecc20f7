# Issue 15 probes (docs/physics.md, Preparation): variants of benchmarks/scenes/i15_small.yaml; read a run with
#   python benchmarks/i15/phi_series.py RUN 0.004 0.048   (bulk packing along the run, from measure/fields)
#   python benchmarks/i15/torque_h5.py RUN 0.02 0.032 4.0 1.5-3   ((M - dL_z/dt)/M_inf by nominal strain)
# issue 15 small-cell probe: rice L/d 3.4, d = 4 mm, paper-like preparation
name: i15_poured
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
  orientation: poured
  insert_packing_fraction: 0.15
  settle_energy: 1.0e-4
  settle_max_time: 0.3
  rest: 0.02
  ramp_angle: 0.05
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
