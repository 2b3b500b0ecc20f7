# A tiny cell of rice-like clumps for the tests: 40 grains, a few thousand steps on the CPU.
name: tiny_rice
assumptions:
  - rice-like clumps of d = 4 mm, L/d = 3.4, density 1450 kg/m^3, E softened to 5 MPa
device: cpu
geometry:
  container_diameter: 0.048
  disc_diameter: 0.028
  particle_count: 40
  wall_segments: 32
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
  seed: 5
  insert_packing_fraction: 0.15
  settle_max_time: 0.05
drive:
  omega: 5.0
run:
  duration:
    time: 0.02
  dt_fraction: 0.1
outputs:
  vtk:
    every: 0.01
  hdf5:
    series_every: 0.002
    snapshot_every: 0.01
  checkpoint_every: 0.02
