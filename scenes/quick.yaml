# A small split-bottom cell of spheres for a first run on the CPU (about a minute on 2 cores).
name: quick
description: >
  Small split-bottom cell of monodisperse spheres: D_p = 12 d, D_c = 20 d, H = 4 d. The disc is
  rough (grains glued on it) and drags the grains above it; the ring and side wall stay still.
assumptions:
  - grains are spheres of d = 4 mm, density 1100 kg/m^3 (a seed-like material)
  - Young's modulus softened to 5 MPa (real seeds are ~100 MPa) so that dt is larger; overlaps stay below 1% of d
  - restitution 0.5, sliding friction 0.5 grain-grain and grain-wall (not measured for this material)
  - the settled packing fraction is 0.6, used to turn H into a particle count
  - the disc carries a random layer of glued grains covering 55% of its area
device: auto
geometry:
  container_diameter: 0.08     # D_c = 20 d, m
  disc_diameter: 0.048         # D_p = 12 d, m
  fill_height: 0.016           # H = 4 d, m
  wall_segments: 64
  disc_roughness: glued
  ring_roughness: smooth
material:
  density: 1100.0              # kg/m^3
  youngs_modulus: 5.0e6        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: sphere
  diameter: 0.004              # m
  distribution: uniform
  width: 0.05                  # diameters uniform in d (1 +- 0.05)
fill:
  method: random
  seed: 1
  packing_fraction: 0.6
  settle_energy: 1.0e-4        # x m g d per grain
  settle_max_time: 0.6         # s
drive:
  omega: 3.0                   # rad/s (rim speed 0.072 m/s)
  start: 0.0
  ramp: 0.02                   # s
run:
  duration:
    time: 0.4                  # s of driving
  dt_fraction: 0.1            # of min(t_c, t_R)
  skin: 0.25
outputs:
  vtk:
    every: 0.02                # s
  hdf5:
    series_every: 0.002        # s
  checkpoint_every: 0.1        # s
measurements:
  shear_zone: true
  torque_transient: true
