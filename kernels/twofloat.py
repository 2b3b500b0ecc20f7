"""Positions as two float32 numbers: x (the rounded position every kernel reads) and x_lo (the
rest), so that the true position is x + x_lo to about 2^-24 of a float32 spacing.

Only the integrators (kernels/integrate.py, kernels/clumps.py) touch x_lo: they add the step's
displacement v dt to it and carry what no longer fits back into x (Knuth's TwoSum, exact in
round-to-nearest float32 arithmetic, no float64 needed). The pair, wall and neighbour kernels keep
reading x alone: contact geometry is resolved to one float32 spacing (7.5e-9 m at |x| = 0.1 m),
while a slow grain's displacements accumulate without rounding away (docs/physics.md).

Invariant after every step: x = fl(x + x_lo), i.e. |x_lo| <= half a float32 spacing of x.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def two_sum(a: wp.vec3, b: wp.vec3):
    """(s, e) with s = fl(a + b) and s + e = a + b exactly, per component (Knuth's TwoSum)."""
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    return s, e


@wp.func
def advance(hi: wp.vec3, lo: wp.vec3, d: wp.vec3):
    """The two-float position (hi, lo) moved by d; the result is normalised (hi = fl(hi + lo)).
    The only rounding is that of lo + d, at most 2^-25 |lo + d| per component."""
    s, e = two_sum(hi, lo + d)
    return s, e


@wp.func
def wrap_pair(hi: wp.vec3, lo: wp.vec3, box: wp.vec3):
    """The two-float position moved into [0, L) along every periodic direction (L = box[k] > 0):
    shifted by a whole box length, exactly (the shift's rounding goes into lo). hi may end exactly
    on L when the true position lies within half a spacing below it."""
    shift = wp.vec3(0.0)
    for k in range(3):
        if box[k] > 0.0:
            shift[k] = -box[k] * wp.floor(hi[k] / box[k])
    s, e = two_sum(hi, shift)  # exact: s + e = hi + shift (s = hi, e = 0 when nothing wraps)
    h, l = two_sum(s, e + lo)
    return h, l
