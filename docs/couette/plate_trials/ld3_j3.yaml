# Plane Couette cell (the paper's simulation setup), L/d = 3; part of the sweep (docs/couette/).
name: t_ld3_j3
description: >
  Plane Couette flow of grains with L/d = 3 between two rough plates at constant pressure,
  periodic along the flow and vorticity directions, plates moving at opposite speeds; alignment
  measured in the central 60% of the gap (Borzsonyi et al.).
assumptions:
  - "the paper's grains, chains of spheres of d = 2 mm, each neighbouring overlap drawn in 30-70% of d and the count chosen for L/d = 3, as rigid clumps (the paper cemented them with unbreakable bonds)"
  - density 1000 kg/m^3; Young's modulus softened to 5 MPa so that dt is larger (E/P = 10000; a contact carrying P d^2 overlaps by 0.4% of d; at 2 MPa chains reached the guard's 10% overlap)
  - restitution 0.5, sliding friction 0.5 (not given in the paper); the plates' glued spheres use the grain-grain constants
  - no gravity; the top plate's mass equals the total grain mass; no servo damping
  - box 12 d x 14 d (flow x vorticity), nominal gap 20 d at packing fraction 0.58 (the grain count follows); the actual gap follows from the pressure
  - nominal inertial number 0.05 (2 V / h d sqrt(rho / P)); the measured one is reported
device: cpu
geometry:
  cell: couette
  couette:
    length: 0.024              # L_x = 12 d, m
    width: 0.028               # L_y = 14 d, m
    gap: 0.040                 # h = 20 d, m
    pressure: 500.0            # P, Pa
    inertial_number: 0.05
    plate_packing: random
    plate_pitch: 0.9
    plate_jitter: 0.3
    plate_damping: 150.0
material:
  density: 1000.0
  youngs_modulus: 5.0e6
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: chain
  diameter: 0.002              # d, m (the width of a chain)
  aspect_ratio: 3.0            # L/d
  templates: 32                # random chains: overlap 30-70% per neighbour pair, count closest to L
fill:
  seed: 3
  packing_fraction: 0.58
  insert_packing_fraction: 0.3
  settle_energy: 1.0e-3        # x P d^3 per grain (grains and plate)
  settle_max_time: 0.45        # s
drive:
  ramp: 0.05                   # s: the plates reach V gently (a step start overlapped chains by 10% of d)
run:
  gravity: 0.0
  duration:
    strain: 10.0               # nominal 2 V t / h
  dt_fraction: 0.1
  skin: 0.25
outputs:
  hdf5:
    series_every: 0.002        # s
  checkpoint_every: 0.2
  png: false
measurements:
  couette: true
  steady_fraction: 0.5
  central_fraction: 0.6
