"""Device side of splitcell: Warp kernels and functions only, no orchestration.

Each module is one Warp compile unit, compiled on its first launch: a scene that never launches
a module (no walls, no clumps) never compiles it.
"""
