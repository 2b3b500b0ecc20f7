# A small split-bottom cell of rice-like grains (L/d = 3.4) for the CPU: about a minute.
name: rice_quick
description: >
  300 rice-like grains (rigid clumps of 13 spheres) in a small cell: D_p = 12 d, D_c = 18 d,
  H about 3.5 d (H/R_p ~ 0.6, so the shear zone still reaches the surface).
  Random initial orientations; watch them lie down while settling and align in the shear zone
  while the disc turns.
assumptions:
  - grains of d = 4 mm, L = 3.4 d, density 1450 kg/m^3 (rice), as rows of spheres inscribed in a prolate spheroid (ends truncated at sphere radius d/4)
  - Young's modulus softened to 10 MPa for a large dt (at 5 MPa rice tips hooked between the glued grains at the disc edge overlap by 10% of d); restitution 0.5, friction 0.5 (not measured)
  - the disc and the ring carry dense hexagonal layers of glued spheres of diameter d (spacing 1.01 d), with a bare band of one d beside the split on the ring. Measured in this cell - with a random glued layer (55% of the area) rice sinks into its gaps at the disc edge, gets hooked and is squeezed to overlaps of 10% of d (the guard stops the run), with a smooth ring too; with dense layers the largest overlap is 1% of d
device: auto
geometry:
  container_diameter: 0.072    # 18 d, m
  disc_diameter: 0.048         # 12 d, m
  particle_count: 300
  wall_segments: 48
  ring_roughness: glued        # level with the glued disc: no step at the split (see assumptions)
  glued_packing: hexagonal     # dense glued layers: rice cannot sink into gaps and get hooked
material:
  density: 1450.0              # kg/m^3
  youngs_modulus: 1.0e7        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: rice
  diameter: 0.004              # m
  aspect_ratio: 3.4
fill:
  seed: 3
  insert_packing_fraction: 0.15
  settle_max_time: 0.3         # s
drive:
  omega: 4.0                   # rad/s
  ramp: 0.01                   # s
run:
  duration:
    time: 0.3                  # s
  dt_fraction: 0.1
outputs:
  vtk:
    every: 0.02                # s
  hdf5:
    series_every: 0.002        # s
  checkpoint_every: 0.1        # s
measurements:
  shear_zone: true
  bands: {count: 5}
  tracers: 0.3                 # many tracers: the small cell has few surface grains
  order: true
  torque_transient: true
