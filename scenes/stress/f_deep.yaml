# Stress (f): a deep bed, H/d = 34 as in the paper, in a narrow cell.
name: f_deep
description: >
  A column of 34 grain diameters in a narrow cell (D_p = 5 d, D_c = 8 d): the largest static
  pressure of the suite at the bottom, and a long fall of the inserted cloud.
assumptions:
  - "spheres of d = 10 mm (so that dt, proportional to d, keeps the long fall and settling within a few ten thousand steps), density 1100 kg/m^3, E softened to 5 MPa, Poisson ratio 0.3, restitution 0.5, friction 0.5"
  - "H = 34 d = 0.34 m (the paper's deepest bed) turned into a particle count with the packing fraction 0.6; a narrow cell D_p = 5 d, D_c = 8 d (the side wall carries part of the weight, Janssen: the bottom pressure stays below the hydrostatic phi rho g H = 2.2 kPa that the pre-run check assumes)"
  - "the disc rough with the project's default glued layer (geometry.glued_packing), the ring smooth"
  - "random fill at the densest insert packing fraction 0.35 (a cloud about 0.8 m high)"
  - "automatic dt: run.dt_fraction 0.1 of min(t_c, t_R)"
  - "settling capped at 0.6 s, then 0.03 s of driving at 4 rad/s: a stability test, not a steady state"
device: cpu
geometry:
  container_diameter: 0.08     # D_c = 8 d, m
  disc_diameter: 0.05          # D_p = 5 d, m
  fill_height: 0.34            # H = 34 d, m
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
  diameter: 0.01               # d, m
fill:
  method: random
  seed: 6
  insert_packing_fraction: 0.35
  settle_max_time: 0.6         # s
drive:
  omega: 4.0                   # rad/s (rim speed 0.1 m/s)
  ramp: 0.005                  # s
run:
  duration:
    time: 0.03                 # s of driving (a short drive: this is a stability test)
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
