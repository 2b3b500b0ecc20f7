# Stress (a): very stiff grains, E = 1e10 Pa, with the automatic time step.
name: a_stiff
description: >
  Glass-like beads of E = 10 GPa (2000 times the project's softened 5 MPa) in a small cell. The
  automatic dt follows the Rayleigh time (dt ~ E^-1/2); the check is that the run is stable with
  it and that overlaps stay tiny.
assumptions:
  - "glass-like spheres of d = 10 mm, density 2500 kg/m^3, E = 1e10 Pa (real glass: 6e10), Poisson ratio 0.3, restitution 0.5, friction 0.5; grains of 1 cm so that dt (proportional to d) allows the settling in a few ten thousand steps"
  - "D_p = 9 d, D_c = 15 d, 150 grains (H about 0.74 d), a lattice fill (a compact cloud: the free fall, at least sqrt(2 z_top / g), sets the step count)"
  - "the disc rough with the project's default glued layer (geometry.glued_packing), the ring smooth"
  - "automatic dt: run.dt_fraction 0.1 of min(t_c, t_R) (t_R is the smaller here)"
  - "settling capped at 0.08 s (the free fall of the cloud takes 0.08 s) and 0.02 s of driving at 4 rad/s: a stability test, not a steady state"
device: cpu
geometry:
  container_diameter: 0.15     # D_c = 15 d, m
  disc_diameter: 0.09          # D_p = 9 d, m
  particle_count: 150
  wall_segments: 48
material:
  density: 2500.0              # kg/m^3
  youngs_modulus: 1.0e10        # Pa
  poisson_ratio: 0.3
  restitution: 0.5
  friction: 0.5
  wall_friction: 0.5
particles:
  shape: sphere
  diameter: 0.01               # d, m
fill:
  method: lattice
  seed: 1
  settle_max_time: 0.08        # s (about the free-fall time of the cloud, the least the runner settles)
drive:
  omega: 4.0                   # rad/s (rim speed 0.18 m/s)
  ramp: 0.005                  # s
run:
  duration:
    time: 0.02                 # s of driving (a short drive: this is a stability test)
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
