# Stress (h): a start with large initial overlaps, 10% of d.
name: h_overlap
description: >
  The base cell's spheres placed on a cubic lattice of pitch 0.9 d, so each grain starts
  overlapping its six neighbours by 0.1 d. Hertz contacts store 8/15 E* sqrt(R*) delta^(5/2)
  each; released, that is far more than the energy the grains need to leave the cell. The pre-
  run check refuses it (see docs/stability.md).
assumptions:
  - "spheres of d = 4 mm, density 1100 kg/m^3 (seed-like), in D_p = 9 d, D_c = 15 d; the disc rough with the project's default glued layer (geometry.glued_packing), the ring smooth"
  - "Young's modulus softened to 5 MPa as in scenes/quick.yaml; Poisson ratio 0.3, restitution 0.5"
  - "automatic dt: run.dt_fraction 0.1 of min(t_c, t_R), as the project's scenes"
  - "friction 0.5 grain-grain and grain-wall"
  - "400 grains on a lattice of pitch 0.9 d (fill.initial_overlap 0.1), jitter 0.005 r"
  - "settling capped at 0.12 s, then 0.04 s of driving at 4 rad/s: a stability test, not a steady state"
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
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: sphere
  diameter: 0.004              # d, m
fill:
  method: lattice
  seed: 8
  initial_overlap: 0.1        # fraction of d: lattice pitch d (1 - 0.1)
  settle_max_time: 0.12        # s
drive:
  omega: 4.0                   # rad/s (rim speed 0.072 m/s)
  ramp: 0.005                  # s
run:
  duration:
    time: 0.04                 # s of driving (a short drive: this is a stability test)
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
