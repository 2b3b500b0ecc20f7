# Stress (j, the companion): frictional grains and walls, mu = 0.9, just below the jam limit.
name: j_mu09_near_limit
description: >
  As j_mu1 with friction 0.9: below the jam limit tan(45 deg - theta/2) = 1, a grain pushed at the
  split slides or rolls away. Accepted by the pre-run check; it must run the same 0.2 s drive
  stably.
assumptions:
  - "spheres of d = 4 mm, density 1100 kg/m^3 (seed-like), in D_p = 9 d, D_c = 15 d; the disc rough with the project's default glued layer (geometry.glued_packing), the ring smooth"
  - "Young's modulus softened to 5 MPa as in scenes/quick.yaml; Poisson ratio 0.3, restitution 0.5"
  - "automatic dt: run.dt_fraction 0.1 of min(t_c, t_R), as the project's scenes"
  - "friction 0.9 grain-grain and grain-wall (material.friction and .wall_friction)"
  - "400 grains"
  - "settling capped at 0.12 s, then 0.2 s of driving at 4 rad/s (the jam needs about 0.1 s to build up)"
device: cpu
geometry:
  container_diameter: 0.06     # D_c = 15 d, m
  disc_diameter: 0.036         # D_p = 9 d, m
  particle_count: 400
  wall_segments: 48
material:
  density: 1100.0              # kg/m^3
  youngs_modulus: 5.0e6        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.9
  wall_friction: 0.9
particles:
  shape: sphere
  diameter: 0.004              # d, m
fill:
  method: random
  seed: 10
  insert_packing_fraction: 0.25
  settle_max_time: 0.12        # s
drive:
  omega: 4.0                   # rad/s (rim speed 0.072 m/s)
  ramp: 0.005                  # s
run:
  duration:
    time: 0.2                  # s of driving (as j_mu1)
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
