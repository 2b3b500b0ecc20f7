# The paper's figure set (issue 18) in the full split-bottom cell: the seven samples of scenes/paper
# (mustard spheres, rice L/d 2.0, 3.4, 4.5, glass cylinders L/d 3.5, pegs L/d 3.3, 5.0) at the paper's
# fastest and middle rotation rates, Omega = 4.2 and 0.52 rad/s, three fills each. The mustard
# spheres are the torque reference: every elongated sample subtracts the mustard run of its own rate
# and seed (measurements.torque_reference: ../mustard names the scene; docs/campaigns.md).
# The paper's slowest rate (0.26 rad/s) is optional: campaigns/paper_figures_026.yaml, same out: folder.
#   splitcell campaign campaigns/paper_figures.yaml --validate   # every combination checked (CPU)
#   splitcell campaign campaigns/paper_figures.yaml              # the runs (GPU: one worker per GPU)
#   splitcell paper runs/paper_figures --out docs/paper          # the figure set and the claims table
# 7 scenes x 2 rates x 3 seeds = 42 runs. Every scene starts from isotropic orientations (their
# preparation block), so each run also gives the orientation transient and the torque transient.
# Cost (docs/examples/slow_h100, one H100): strain 15 at 4.2 rad/s ~1.5-2.5 min per run, at 0.52 rad/s
# ~4-10 min per run (the 0.52 rad/s run takes ~8x the steps per unit strain).
name: paper_figures
description: theta_av, S, D against the rate and L/d, orientation and torque transients from the random start (issue 18)
scenes:
  - ../scenes/paper/mustard.yaml
  - ../scenes/paper/rice20.yaml
  - ../scenes/paper/rice34.yaml
  - ../scenes/paper/rice45.yaml
  - ../scenes/paper/glass35.yaml   # the glass cylinders, L/d 3.5 (the orientation transient sample of the paper's Fig. 4)
  - ../scenes/paper/peg33.yaml
  - ../scenes/paper/peg50.yaml
set:
  outputs.vtk.every: null          # HDF5 only: GPU servers often lack pyvista (splitcell export rebuilds VTK)
grid:
  drive.omega: [4.2, 0.52]         # rad/s, the paper's fastest and middle rates
seeds: [1, 2, 3]                   # fill.seed: three independent fills of each cell at each rate
out: ../runs/paper_figures         # relative to this file
