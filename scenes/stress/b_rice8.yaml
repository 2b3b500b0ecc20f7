# Stress (b): elongated grains, rice of L/d = 8.
name: b_rice8
description: >
  Rice-like clumps of L/d = 8 (about 30 member spheres each, tips of radius d/4) in a small
  cell: long lever arms, heavy clumps (m* of a member contact is the clump mass) and small tip
  spheres.
assumptions:
  - "rice-like clumps of d = 4 mm, L = 8 d, density 1450 kg/m^3: rows of spheres inscribed in a prolate spheroid, ends truncated at member radius d/4 (shapes.rice)"
  - "D_p = 10 d, D_c = 16 d (the larger end of the small cells: a grain is half the container wide), 60 grains (H about 2.2 d)"
  - "Young's modulus softened to 5 MPa; Poisson ratio 0.3, restitution 0.5, friction 0.5 grain-grain and grain-wall"
  - "the disc rough with the project's default glued layer of spheres of diameter d (geometry.glued_packing), the ring smooth"
  - "automatic dt: run.dt_fraction 0.1 of min(t_c, t_R)"
  - "settling capped at 0.15 s, 0.05 s of driving at 4 rad/s: a stability test, not a steady state"
device: cpu
geometry:
  container_diameter: 0.064    # D_c = 16 d, m
  disc_diameter: 0.04          # D_p = 10 d, m
  particle_count: 60
  wall_segments: 48
material:
  density: 1450.0              # kg/m^3
  youngs_modulus: 5.0e6        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: rice
  diameter: 0.004              # d, m
  aspect_ratio: 8.0
fill:
  seed: 2
  insert_packing_fraction: 0.15
  settle_max_time: 0.15        # s
drive:
  omega: 4.0                   # rad/s (rim speed 0.072 m/s)
  ramp: 0.005                  # s
run:
  duration:
    time: 0.05                 # s of driving (a short drive: this is a stability test)
  dt_fraction: 0.1
  guard:
    max_overlap: 0.1           # fraction of d (the default)
    every: 50                  # steps (the default)
outputs:
  vtk:
    every: null                # HDF5 only
  hdf5:
    series_every: 0.001        # s
  checkpoint_every: null
  png: false
