# The paper's split-bottom cell (Borzsonyi et al.) with wooden pegs, L/d = 3.3. Meant for a GPU.
name: peg33
description: >
  wooden pegs, L/d = 3.3 in the paper's cell: D_p = 80 d, D_c = 140 d, H = 11 d, random initial orientations,
  the disc rough (glued grains), driven at the paper's fastest rate Omega = 4.2 rad/s.
assumptions:
  - grain diameter d = 5 mm, L = 3.3 d; density 700 kg/m^3 (single grain)
  - pegs are rows of equal spheres with 0.7 d end spheres (chamfered ends)
  - grains are rigid clumps of overlapping spheres; mass and inertia of the union of the spheres
  - Young's modulus softened to 5 MPa (real grains ~1-60 GPa) for a larger dt; overlaps stay near 1% of d; checked at 1.25 MPa by campaigns/paper_checks.yaml (docs/paper.md)
  - time step dt = 0.1 x the Rayleigh time (run.dt_fraction 0.1, about 1/22 of the contact time), for speed; checked against 0.05 and 0.2 by campaigns/paper_checks.yaml
  - "neighbour-list skin 0.2 d (run.skin), for speed only: the list is rebuilt when any sphere moved more than skin/2, so no contact is missed"
  - "nominal strain 15 (Omega R_p t / H), the steady window its second half (strain 7.5-15): a short run, long enough for the orientation transient (at 5 theta_av was still falling: docs/examples/rice34_h200)"
  - Poisson ratio 0.3, restitution 0.5, sliding friction 0.5 grain-grain and grain-wall (not measured in the paper)
  - the settled packing fraction is 0.58, used to turn H into a grain count
  - D_p = 0.4 m and D_c = 0.7 m (80 d and 140 d)
  - the disc is made rough by a random layer of glued spheres of diameter d covering 55% of its area; the ring is smooth
  - Omega = 4.2 rad/s, the paper's fastest rate (theta_av does not depend on the rate in the paper), so a given strain takes the fewest steps
  - "preparation (all paper scenes alike): a loose random cloud at packing 0.15, compacted without friction and with the clumps' rotation frozen (isotropic orientations), then friction on and settled to 1e-4 m g d per grain, 0.1 s at rest, the disc ramped over 0.05 rad"
device: auto
geometry:
  container_diameter: 0.7     # D_c = 140 d, m
  disc_diameter: 0.4          # D_p = 80 d, m
  fill_height: 0.055             # H = 11 d, m
  wall_segments: 256
  disc_roughness: glued
material:
  density: 700               # kg/m^3
  youngs_modulus: 5.0e6        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: peg
  diameter: 0.005              # m
  aspect_ratio: 3.3
fill:
  method: random
  seed: 1
  packing_fraction: 0.58
preparation:                   # the one protocol of every paper scene (docs/physics.md, Preparation)
  orientation: isotropic       # the paper starts "from an initially random orientation"; spheres get the same compaction
  insert_packing_fraction: 0.15
  settle_energy: 1.0e-4        # settled: mean kinetic energy per grain below 1e-4 m g d
  settle_max_time: 1.0         # s
  rest: 0.1                    # s at rest after the criterion, before the disc starts
  ramp_angle: 0.05             # rad of disc angle: 0.024 s at 4.2 rad/s, 0.19 s at 0.52, 0.38 s at 0.26
drive:
  omega: 4.2                   # rad/s
run:
  duration:
    strain: 15.0               # nominal strain Omega R_p t / H (at 5 theta_av was still falling: docs/examples/rice34_h200)
  dt_fraction: 0.1
  skin: 0.2
outputs:
  vtk:
    every: 0.05                # s
  hdf5:
    series_every: 0.002        # s
  checkpoint_every: 0.1        # s
measurements:
  shear_zone: true             # omega(r, z), erf fits of the zone, 10% borders
  bands: {count: 15}           # surface bands of width d across the zone
  tracers: 0.06                # 6% of the grains are surface tracers, as in the paper
  order: true                  # 3D order tensor of a surface (2 d) and a bulk (4 d) layer
  torque_transient: true
  torque_reference: ../mustard # the mustard run's folder, relative to this run's folder
  sample_every: 0.004          # s
