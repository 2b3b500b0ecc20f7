# The plane Couette cell (the paper's simulations): chains of L/d 1 to 5, each at three inertial
# numbers and with two fills. The committed docs/couette/ table is `splitcell sweep` of the five
# scenes as they are (one rate, one fill); this grid adds theta_av and S against I.
#   splitcell campaign campaigns/couette.yaml --device cpu      # 5 x 3 x 2 = 30 CPU runs
name: couette
description: theta_av, S and mu against L/d and against the inertial number I
scenes:
  - ../scenes/couette/ld1.yaml
  - ../scenes/couette/ld2.yaml
  - ../scenes/couette/ld3.yaml
  - ../scenes/couette/ld4.yaml
  - ../scenes/couette/ld5.yaml
grid:
  geometry.couette.inertial_number: [0.02, 0.05, 0.1]
seeds: [3, 4]
out: ../runs/couette_campaign
