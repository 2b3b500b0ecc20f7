"""Periodic box helpers (plane shear cell): minimum image and wrapping.

box = (L_x, L_y, L_z); a length of 0 means that direction is not periodic. The kernels that use
these are compiled in a periodic variant only (kernel factories with wp.static): split-bottom
scenes never run this code.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def min_image(d: wp.vec3, box: wp.vec3):
    """The shortest periodic image of the separation d."""
    out = d
    for k in range(3):
        if box[k] > 0.0:
            out[k] = d[k] - box[k] * wp.floor(d[k] / box[k] + 0.5)
    return out


@wp.func
def wrap(p: wp.vec3, box: wp.vec3):
    """p moved into [0, L) along every periodic direction."""
    out = p
    for k in range(3):
        if box[k] > 0.0:
            out[k] = p[k] - box[k] * wp.floor(p[k] / box[k])
    return out
