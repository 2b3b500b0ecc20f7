# Plane Couette cell (the paper's simulation setup), L/d = 5; part of the sweep (docs/couette/).
name: t_ld5_5MPa
description: >
  Plane Couette flow of grains with L/d = 5 between two rough plates at constant pressure,
  periodic along the flow and vorticity directions, plates moving at opposite speeds; alignment
  measured in the central 60% of the gap (Borzsonyi et al.).
assumptions:
  - "the paper's grains, chains of spheres of d = 2 mm, each neighbouring overlap drawn in 30-70% of d and the count chosen for L/d = 5, as rigid clumps (the paper cemented them with unbreakable bonds)"
  - "density 1000 kg/m^3; Young's modulus 20 MPa (E/P = 40000; a contact carrying P d^2 overlaps by 0.16% of d), 4x stiffer than the other scenes: at 5 MPa chains of L/d 5 wedged against the plates overlapped them by 10% of d (the guard), overlaps scale as E^-2/3; dt is half as long"
  - restitution 0.5, sliding friction 0.5 (not given in the paper); the plates' glued spheres use the grain-grain constants
  - "rough plates: a saturated random layer of glued spheres (centres >= 0.9 d apart, height jitter 0.1 d) with sparse glued bumps (>= 2 d apart) on it; a hexagonal 1.2 d layer let the grains slip (central shear rate 0.2-0.55 of 2 V / h)"
  - no gravity; the top plate's mass equals the total grain mass; servo damping 150 /s (the undamped plate rang at ~25 Hz with +-30% of P)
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
    plate_packing: random      # a saturated random layer of glued spheres of diameter d (no lattice: no layering, no crystallisation)
    plate_pitch: 0.9           # centres at least 0.9 d apart; no hole wider than 0.9 d (no grain fits through)
    plate_bumps: 2.0           # plus glued spheres resting on it, at least 2 d apart: bumps ~d high that grains lock between
    plate_damping: 150.0       # 1/s, about the plate's ringing frequency (2 pi x 25 Hz): damps the undamped plate's oscillation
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
  aspect_ratio: 5.0            # L/d
  templates: 32                # random chains: overlap 30-70% per neighbour pair, count closest to L
fill:
  seed: 5
  packing_fraction: 0.58
  insert_packing_fraction: 0.22
  settle_energy: 1.0e-3        # x P d^3 per grain (grains and plate)
  settle_max_time: 0.45        # s
drive:
  ramp: 0.05                   # s: the plates reach V gently (a step start overlapped chains by 10% of d)
run:
  gravity: 0.0
  duration:
    strain: 15.0
  dt_fraction: 0.1
  skin: 0.25
outputs:
  hdf5:
    series_every: 0.002        # s
  checkpoint_every: 0.2
  png: false
measurements:
  couette: true
  steady_fraction: 0.5        # the last half: nominal strain 20-40 (at 20, S of L/d 5 was still rising)
  central_fraction: 0.6
