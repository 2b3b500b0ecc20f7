# A tiny cell for the tests: 150 grains, a few thousand steps on the CPU.
name: tiny
assumptions:
  - spheres of d = 4 mm, density 1100 kg/m^3, E softened to 5 MPa for a large dt
device: cpu
geometry:
  container_diameter: 0.048
  disc_diameter: 0.028
  particle_count: 150
  wall_segments: 32
material:
  density: 1100.0
  youngs_modulus: 5.0e6
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  diameter: 0.004
  distribution: uniform
  width: 0.05
fill:
  seed: 3
  settle_max_time: 0.06
drive:
  omega: 5.0
  ramp: 0.005
run:
  duration:
    time: 0.02
  dt_fraction: 0.1
outputs:
  vtk:
    every: 0.01
  hdf5:
    series_every: 0.002
  checkpoint_every: 0.02
