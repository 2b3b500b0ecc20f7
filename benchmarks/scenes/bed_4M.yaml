# Benchmark (issue 7, GPU performance): a dense bed of about 4M spheres in the split-bottom cell,
# Hertz-Mindlin contacts with the walls, the disc turning. For benchmarks/bench_throughput.py and
# benchmarks/gpu_suite.sh; meant for a GPU. Not a paper scene: no measurements, no VTK.
name: bed_4M
description: >
  Split-bottom cell scaled from the paper's (D_p/D_c = 0.57, H/D_c = 0.079 kept): D_c = 384 d,
  D_p = 220 d, H = 30.4 d, spheres of d = 2 mm with a +-5% spread, E = 10 MPa, the disc rough (glued
  spheres), the disc rim at the paper cell's speed. Filled on a jittered face-centred cubic
  lattice, dense from the start.
assumptions:
  - spheres of mean d = 2.0 mm with a uniform +-5% spread (1.9-2.1 mm), density 1200 kg/m^3 (mustard-seed-like)
  - Young's modulus 10 MPa (the peer benchmark's), Poisson ratio 0.3, restitution 0.5, sliding friction 0.5 grain-grain and grain-wall
  - the settled packing fraction is 0.6, used to turn H = 60.7 mm into a particle count (the bed settles to ~0.55-0.6)
  - the cell keeps the paper's aspect (D_p/D_c = 80/140, H/D_c = 11/140); D_c = 0.768 m, D_p = 0.44 m
  - the spheres start on a jittered face-centred cubic lattice of pitch 1.02 d_max (packing ~0.66, crystalline, denser than a random bed of ~0.6, so at least as many contacts per sphere), so the bed is dense after a short settling (stated with each result)
  - the disc is made rough by a random layer of glued spheres covering 55% of its area, as in the mustard scene; the ring is smooth
  - Omega = 1.527 rad/s, so that the disc rim moves at 0.336 m/s, as the paper cell's at 4.2 rad/s
  - wall_segments set so that the side wall's facets are ~3.4 mm wide, as in the paper cell
device: auto
geometry:
  container_diameter: 0.768       # D_c = 384 d, m
  disc_diameter: 0.44          # D_p = 220 d, m
  fill_height: 0.0607           # H = 30.4 d, m
  wall_segments: 704
  disc_roughness: glued
  ring_roughness: smooth
material:
  density: 1200.0              # kg/m^3
  youngs_modulus: 1.0e7        # Pa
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
  method: hexagonal            # face-centred cubic stacking: starts at packing ~0.66, so settling is short
  seed: 1
  packing_fraction: 0.6
  settle_energy: 1.0e-4
  settle_max_time: 1.0         # s
drive:
  omega: 1.527                # rad/s, rim speed 0.336 m/s
  start: 0.0
  ramp: 0.05                   # s
run:
  duration:
    time: 0.5                  # s (a full `splitcell run`; the benchmark times steps only)
  dt_fraction: 0.1
  skin: 0.2
outputs:
  vtk:
    every: null                # no VTK (GPU servers often lack pyvista)
  hdf5:
    series_every: 0.002        # s
  checkpoint_every: null
