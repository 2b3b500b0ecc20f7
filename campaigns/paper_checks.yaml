# Checks of the paper scenes' cost-saving choices (issue 18, items 3 and 6), at one point: rice L/d 3.4
# (scenes/paper/rice34.yaml) at Omega = 4.2 rad/s, two fills (seeds 1 and 2), every run under the same
# preparation protocol and a shorter drive (nominal strain 8; the steady window is its second half).
# Two seeds, not one: the Couette dt and stiffness ladders on the CPU (docs/paper.md, Checks) gave a
# seed-to-seed sd of theta_av about 2x a run's own error, so one fill per variant can read
# "sensitive" from the fill alone; `splitcell paper` combines each variant's seeds (and the reference's).
#   - the time step: run.dt_fraction 0.05, 0.1 (the scenes' value, the reference), 0.2 (the schema's upper bound)
#   - the softened stiffness: material.youngs_modulus 5 MPa (the scenes' value: the reference run above) and
#     2.5 MPa (a half: the Rayleigh time and dt x sqrt(2); dt_fraction stays 0.1). Not a quarter: on one H100
#     (2026-12-15, docs/examples/checks_h100/refused) 1.25 MPa was refused by the preflight (a head-on landing
#     of two grains at the pour's 1.36 m/s overlaps by 0.101 d > run.guard.max_overlap 0.1), and 1.3 MPa was
#     stopped by the guard during the pour's landing (t = 0.34 s, overlap 0.106 d). At 2.5 MPa the preflight's
#     equal-grain landing is 0.077 d; its worst case, a grain on a glued one head-on, is 0.11 d (a warning; the
#     1.3 MPa run's actual 0.106 d scales to about 0.08 d), so the run should pass, not certainly
#   - the isotropic compaction's time step (issue 19): preparation.compaction_dt_fraction 0.2 (the compaction
#     and its taps at 0.2 x min(t_c, t_R); settling and drive at the run's 0.1) against null (the scenes': the
#     compaction at the run's dt, the reference run above)
# A ladder is not a Cartesian product: three entries of the one scene file, each with a grid of its own
# (docs/campaigns.md), so (3 + 1 + 1) variants x 2 seeds = 10 runs and no combined variant. Every run differs
# from the reference of its seed (dt_fraction 0.1, E 5 MPa, compaction dt null) only in the one key: same
# seed, same protocol; `splitcell paper` finds them by comparing the runs' resolved scene.yaml with the seed
# left out (docs/paper.md, Checks) and compares each variant's two seeds, combined, with the reference's two.
# No mustard run: the torque reference is switched off in all ten alike (M_inf is the raw plateau).
#   splitcell campaign campaigns/paper_checks.yaml --validate        # the 10 runs checked on the CPU (~2 s)
#   splitcell campaign campaigns/paper_checks.yaml                   # the runs (GPU)
#   splitcell paper runs/paper_figures runs/paper_checks --out docs/paper   # the checks section, error_vs_time.png
# Expected cost on one H200 (from docs/examples/protocol_h200, strain 15: setup 17 s, compaction 16 s and
# settling 8 s at dt_fraction 0.1, 0.82 ms of loop per drive step, 117k drive steps): at strain 8 about
# 95 s for the reference, 170 s at dt_fraction 0.05 (twice the steps of the preparation and drive), 60 s at
# dt_fraction 0.2 and 70 s at 2.5 MPa; compaction_dt_fraction 0.2 halves the compaction's steps (~29.7k ->
# ~14.9k at L/d 3.4): about 95 - 8 = 87 s; about 8 min per seed, 16 min for the two, plus the kernel
# compilation on a cold cache.
# Measured on one H100 (docs/examples/checks_h100, seed 1, tree bbb990a): the reference 79.9 s (cold kernel
# cache) and dt_fraction 0.2 47.6 s (warm); the costs `splitcell paper` reports are those of the card each run records.
name: paper_checks
description: dt ladder (dt_fraction 0.05, 0.1, 0.2), softer grains (E 2.5 MPa) and the compaction at dt_fraction 0.2 for rice L/d 3.4 at 4.2 rad/s, two fills (seeds 1, 2), strain 8
scenes:
  - scene: ../scenes/paper/rice34.yaml   # the dt ladder; 0.1 is the reference (the scenes' value)
    grid:
      run.dt_fraction: [0.05, 0.1, 0.2]
  - scene: ../scenes/paper/rice34.yaml   # the stiffness check, at the scenes' dt_fraction 0.1
    grid:
      material.youngs_modulus: [2.5e+6]  # Pa (YAML needs the exponent sign for a float); the reference is the 5 MPa run of the ladder
  - scene: ../scenes/paper/rice34.yaml   # the compaction's own time step; the reference is the ladder's 0.1 run (null)
    grid:
      preparation.compaction_dt_fraction: [0.2]  # x min(t_c, t_R), dimensionless; the drive stays at run.dt_fraction 0.1
set:
  run.duration.strain: 8.0               # nominal strain (the scenes: 15); steady window = its second half
  outputs.vtk.every: null                # HDF5 only: GPU servers often lack pyvista
  measurements.torque_reference: null    # no mustard run in this set: the same (none) for every run
seeds: [1, 2]                            # fill.seed: two fills, each variant run with both
out: ../runs/paper_checks                # relative to this file
