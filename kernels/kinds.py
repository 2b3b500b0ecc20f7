"""Sphere kinds: one definition for the host (model.py) and the kernels (Warp constants)."""

import warp as wp

KIND_FREE = wp.constant(0)  # a free sphere (translates and rotates)
KIND_DISC = wp.constant(1)  # glued to the rotating disc
KIND_STATIC = wp.constant(2)  # glued to a static surface
KIND_CLUMP = wp.constant(3)  # member of a rigid clump (moved by kernels/clumps.py)
KIND_PLATE_BOTTOM = wp.constant(4)  # glued to the bottom plate of the plane shear cell (moves at -V along x)
KIND_PLATE_TOP = wp.constant(5)  # glued to the top plate (moves at +V along x; servo along z: kernels/plates.py)
