# Stress (e): a slow disc, inertial number near 2e-4 (the paper's lower end).
name: e_slow
description: >
  The base cell of spheres with the disc at Omega = 6.2e-3 rad/s: the inertial number of the
  shear zone is about 2e-4. In 0.05 s the disc turns by 3e-4 rad only; the case tests that the
  quasi-static bed stays stable. The disc rim moves about one float32 spacing of the coordinates
  per step: the two-float positions (issue 16) resolve that, so the pre-run check no longer warns
  (see docs/stability.md).
assumptions:
  - "spheres of d = 4 mm, density 1100 kg/m^3 (seed-like), in D_p = 9 d, D_c = 15 d; the disc rough with the project's default glued layer (geometry.glued_packing), the ring smooth"
  - "Young's modulus softened to 5 MPa as in scenes/quick.yaml; Poisson ratio 0.3, restitution 0.5"
  - "automatic dt: run.dt_fraction 0.1 of min(t_c, t_R), as the project's scenes"
  - "friction 0.5 grain-grain and grain-wall"
  - "inertial number I = gamma_dot d sqrt(rho/P) estimated with 600 grains filling H = 600 (pi/6) d^3 / (0.6 pi R_c^2) = 2.96 d = 11.9 mm, the mid-depth pressure P = phi rho g H/2 = 38.4 Pa (phi = 0.6), so sqrt(rho/P) = 5.35 s/m, and the shear rate gamma_dot = Omega R_p / W with a shear zone of width W = 3 d = 12 mm at the rim R_p = 18 mm"
  - "I = 2e-4 needs gamma_dot = 9.3e-3 1/s, so Omega = gamma_dot W / R_p = 6.2e-3 rad/s (rim speed 1.1e-4 m/s)"
  - "settling capped at 0.12 s, then 0.05 s of driving at 6.2e-3 rad/s: a stability test, not a steady state (a strain of 5e-4)"
device: cpu
geometry:
  container_diameter: 0.06     # D_c = 15 d, m
  disc_diameter: 0.036         # D_p = 9 d, m
  particle_count: 600
  wall_segments: 48
material:
  density: 1100.0              # kg/m^3
  youngs_modulus: 5.0e6        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: sphere
  diameter: 0.004              # d, m
fill:
  method: random
  seed: 5
  insert_packing_fraction: 0.25
  settle_max_time: 0.12        # s
drive:
  omega: 0.0062                # rad/s: I ~ 2e-4 (see assumptions); rim speed 1.1e-4 m/s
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
