name: rice34
description: 'rice grains (medium), L/d = 3.4 in the paper''s cell: D_p = 80 d, D_c
  = 140 d, H = 11 d, random initial orientations, the disc rough (glued grains), driven
  at the paper''s fastest rate Omega = 4.2 rad/s.

  '
assumptions:
- grain diameter d = 2 mm, L = 3.4 d; density 1450 kg/m^3 (single grain)
- rice grains are rows of spheres inscribed in a prolate spheroid (ends truncated
  at sphere radius d/4)
- grains are rigid clumps of overlapping spheres; mass and inertia of the union of
  the spheres
- Young's modulus softened to 5 MPa (real grains ~1-60 GPa) for a larger dt; overlaps
  stay near 1% of d; checked at 1.25 MPa by campaigns/paper_checks.yaml (docs/paper.md)
- time step dt = 0.1 x the Rayleigh time (run.dt_fraction 0.1, about 1/22 of the contact
  time), for speed; checked against 0.05 and 0.2 by campaigns/paper_checks.yaml
- 'neighbour-list skin 0.2 d (run.skin), for speed only: the list is rebuilt when
  any sphere moved more than skin/2, so no contact is missed'
- 'nominal strain 15 (Omega R_p t / H), the steady window its second half (strain
  7.5-15): a short run, long enough for the orientation transient (at 5 theta_av was
  still falling: docs/examples/rice34_h200)'
- Poisson ratio 0.3, restitution 0.5, sliding friction 0.5 grain-grain and grain-wall
  (not measured in the paper)
- the settled packing fraction is 0.58, used to turn H into a grain count
- D_p = 0.16 m and D_c = 0.28 m (80 d and 140 d)
- the disc is made rough by a random layer of glued spheres of diameter d covering
  55% of its area; the ring is smooth
- Omega = 4.2 rad/s, the paper's fastest rate (theta_av does not depend on the rate
  in the paper), so a given strain takes the fewest steps
- 'preparation (all paper scenes alike): a loose random cloud at packing 0.15, compacted
  without friction and with the clumps'' rotation frozen (isotropic orientations),
  then friction on and settled to 1e-4 m g d per grain, 0.1 s at rest, the disc ramped
  over 0.05 rad'
device: auto
geometry:
  cell: split_bottom
  couette: null
  container_diameter: 0.28
  disc_diameter: 0.16
  container_height: null
  fill_height: 0.022
  particle_count: null
  wall_segments: 256
  disc_roughness: glued
  ring_roughness: smooth
  glued_packing: random
  glued_fraction: 0.55
  ring_glue_clearance: 1.0
  extra_walls: []
material:
  density: 1450.0
  youngs_modulus: 5000000.0
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
  wall_youngs_modulus: null
  wall_poisson_ratio: null
particles:
  shape: rice
  diameter: 0.002
  aspect_ratio: 3.4
  templates: 32
  custom: null
  distribution: mono
  width: 0.0
fill:
  method: random
  seed: 1
  packing_fraction: 0.58
  insert_packing_fraction: 0.15
  settle_energy: 0.0001
  settle_max_time: 1.0
  initial_overlap: 0.0
  orientation: isotropic
  compaction_time: null
  compaction_rotation: frozen
  compaction_dt_fraction: 0.2
  compaction_taps: 0
  tap_height: 0.5
  isotropy_tolerance: 0.1
preparation:
  orientation: isotropic
  compaction_time: null
  compaction_rotation: frozen
  compaction_dt_fraction: 0.2
  compaction_taps: 0
  tap_height: 0.5
  isotropy_tolerance: 0.1
  insert_packing_fraction: 0.15
  settle_energy: 0.0001
  settle_max_time: 1.0
  rest: 0.1
  ramp_angle: 0.05
  ramp_strain: null
drive:
  omega: 4.2
  start: 0.1
  ramp: 0.023809523809523808
run:
  duration:
    time: null
    turns: null
    strain: 15.0
  dt: null
  dt_fraction: 0.2
  gravity: 9.81
  skin: 0.2
  guard:
    max_overlap: 0.1
    max_speed: null
    every: 50
outputs:
  vtk:
    every: null
  hdf5:
    series_every: 0.002
    snapshot_every: null
  checkpoint_every: 0.1
  png: true
measurements:
  shear_zone: true
  bands:
    count: 15
    width: null
  tracers: 0.06
  order: true
  torque_transient: true
  energy_audit: false
  torque_reference: null
  couette: false
  central_fraction: 0.6
  sample_every: 0.004
  steady_fraction: 0.5
  surface_depth: 2.0
  bulk_depth: 4.0
