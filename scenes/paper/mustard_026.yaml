# scenes/paper/mustard.yaml driven at the paper's slowest rate Omega = 0.26 rad/s (issue 15; as the 0.52 rad/s scene of issue 16): the
# same cell, grains, seed and preparation; only the drive and the output intervals (per unit of
# strain, as at 4.2 rad/s) differ. For the rate independence of the zone shape: compare its
# shear-zone fit and bands (results.json of splitcell analyze) with the 4.2 rad/s run. Meant for a GPU.
name: mustard_026
description: >
  Split-bottom cell of the paper: D_p = 80 d, D_c = 140 d, H = 11 d, mustard seeds as slightly
  polydisperse spheres, the disc rough (glued seeds), driven at Omega = 0.26 rad/s, the paper's
  slowest rate, to nominal strain 15 like the 4.2 rad/s scene (15.9 s of driving, about 1,970,000
  steps at dt = 8.06 us: about 16x the 4.2 rad/s run's drive steps). The reference curve for
  rice34_026.
assumptions:
  - mustard seeds are spheres of mean d = 2.0 mm with a uniform +-5% spread (seeds of 1.8-2.2 mm)
  - seed density 1200 kg/m^3 (single seed, not bulk)
  - Young's modulus softened to 5 MPa (real seeds ~100 MPa) for a larger dt; overlaps stay near 1% of d; checked at 1.25 MPa by campaigns/paper_checks.yaml (docs/paper.md)
  - time step dt = 0.1 x the Rayleigh time (run.dt_fraction 0.1, about 1/22 of the contact time), for speed; checked against 0.05 and 0.2 by campaigns/paper_checks.yaml
  - "neighbour-list skin 0.2 d (run.skin), for speed only: the list is rebuilt when any sphere moved more than skin/2, so no contact is missed"
  - Poisson ratio 0.3, restitution 0.5, sliding friction 0.5 (grain-grain and grain-wall); not measured in the paper
  - the settled packing fraction is 0.6, used to turn H = 22 mm into a particle count
  - the disc is made rough by a random layer of glued seeds covering 55% of its area; the ring is smooth
  - D_p = 0.16 m and D_c = 0.28 m (80 d and 140 d for d = 2 mm)
  - Omega = 0.26 rad/s, the paper's slowest rate (rim speed 0.021 m/s); everything else as in scenes/paper/mustard.yaml
  - "nominal strain 15 (Omega R_p t / H), the same as the 4.2 rad/s scene, so the steady windows (the second half: strain 7.5-15) match; the zone fit and bands need the steady profile, which the 4.2 rad/s runs reach well before strain 7.5"
  - output intervals 16.15 x those at 4.2 rad/s (4.2 / 0.26; twice those at 0.52 rad/s), so that samples and rows per unit of strain match
  - "positions resolve the slow grains of the tails and the creep (two-float positions, issue 16): at this rate a grain at 1% of the rim speed moves 0.02 float32 spacings per step"
  - "preparation (all paper scenes alike): a loose random cloud at packing 0.15, compacted without friction and with the clumps' rotation frozen (isotropic orientations), then friction on and settled to 1e-4 m g d per grain, 0.1 s at rest, the disc ramped over 0.05 rad"
device: auto
geometry:
  container_diameter: 0.28     # D_c = 140 d, m
  disc_diameter: 0.16          # D_p = 80 d, m
  fill_height: 0.022           # H = 11 d, m
  wall_segments: 256
  disc_roughness: glued
  ring_roughness: smooth
material:
  density: 1200.0              # kg/m^3
  youngs_modulus: 5.0e6        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: sphere
  diameter: 0.002              # m
  distribution: uniform
  width: 0.05
fill:
  method: random
  seed: 1
  packing_fraction: 0.6
preparation:                   # the one protocol of every paper scene (docs/physics.md, Preparation)
  orientation: isotropic       # the paper starts "from an initially random orientation"; spheres get the same compaction
  insert_packing_fraction: 0.15
  settle_energy: 1.0e-4        # settled: mean kinetic energy per grain below 1e-4 m g d
  settle_max_time: 1.0         # s
  rest: 0.1                    # s at rest after the criterion, before the disc starts
  ramp_angle: 0.05             # rad of disc angle: 0.024 s at 4.2 rad/s, 0.19 s at 0.52, 0.38 s at 0.26
drive:
  omega: 0.26                  # rad/s, the paper's slowest rate
run:
  duration:
    strain: 15.0               # nominal strain Omega R_p t / H, as at 4.2 rad/s: 15.9 s of driving
  dt_fraction: 0.1
  skin: 0.2
outputs:
  vtk:
    every: 0.8                 # s
  hdf5:
    series_every: 0.032        # s
  checkpoint_every: 1.6        # s (about 10 checkpoints: runs longer than one GPU call resume)
measurements:
  shear_zone: true             # omega(r, z), erf fits of the zone, 10% borders
  bands: {count: 15}           # surface bands of width d across the zone
  torque_transient: true       # the reference curve the elongated samples subtract
  sample_every: 0.064          # s (0.004 s at 4.2 rad/s)
