# A tiny plane Couette cell for the tests: ~80 chains (L/d 2.5) in a 6 d x 6 d box, gap ~6 d.
name: tiny_couette
assumptions:
  - chains of d = 2 mm, E softened to 1 MPa, no gravity
device: cpu
geometry:
  cell: couette
  couette:
    length: 0.012
    width: 0.012
    gap: 0.012
    pressure: 500.0
    inertial_number: 0.05
    plate_pitch: 1.2
material:
  density: 1000.0
  youngs_modulus: 1.0e6
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: chain
  diameter: 0.002
  aspect_ratio: 2.5
  templates: 8
fill:
  seed: 2
  insert_packing_fraction: 0.3
  settle_energy: 1.0e-3
  settle_max_time: 0.2
run:
  gravity: 0.0
  duration:
    strain: 2.0
  dt_fraction: 0.1
outputs:
  hdf5:
    series_every: 0.002
  checkpoint_every: 0.05
  png: false
measurements:
  couette: true
