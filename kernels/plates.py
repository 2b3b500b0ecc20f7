"""The plane shear cell's top plate: force reduction and servo, one thread.

The plates are layers of glued spheres (kind 4: bottom, kind 5: top), stored contiguously
(bottom_start .. top_start - 1, top_start .. top_end - 1). Each step, after the contact kernels
and before the integration, one thread sums the contact forces on the plate spheres in index
order (deterministic on every device, no atomics) and advances the top plate along z:

    M dv/dt = F_z(grains on the top plate) - P A - M c v + M g_z       (servo to the pressure P)
    v <- clamp(v + a dt, -v_max, v_max);  z <- z + v dt               (symplectic Euler)

plate (float64): [0] z offset of the top plate from its reference (m), [1] its z velocity (m/s),
[2] steps at which the speed limit acted, [3..8] sums over steps of (F_x, F_z) on the top plate,
(F_x, F_z) on the bottom plate (N), the z offset (m) and the square of the z velocity, [9] steps
summed (the host reads and resets [3..9] at every series row).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

PLATE_SLOTS = 10


@wp.kernel
def plate_step(
    force: wp.array(dtype=wp.vec3),
    bottom_start: int,
    top_start: int,
    top_end: int,
    pressure_force: float,
    mass: float,
    damping: float,
    v_max: float,
    gravity_z: float,
    dt: float,
    plate: wp.array(dtype=wp.float64),
):
    ftx = wp.float64(0.0)
    ftz = wp.float64(0.0)
    fbx = wp.float64(0.0)
    fbz = wp.float64(0.0)
    for i in range(bottom_start, top_start):
        f = force[i]
        fbx += wp.float64(f[0])
        fbz += wp.float64(f[2])
    for i in range(top_start, top_end):
        f = force[i]
        ftx += wp.float64(f[0])
        ftz += wp.float64(f[2])
    m = wp.float64(mass)
    v = plate[1]
    a = (ftz - wp.float64(pressure_force)) / m - wp.float64(damping) * v + wp.float64(gravity_z)
    v = v + a * wp.float64(dt)
    vm = wp.float64(v_max)
    if v > vm:
        v = vm
        plate[2] = plate[2] + wp.float64(1.0)
    elif v < -vm:
        v = -vm
        plate[2] = plate[2] + wp.float64(1.0)
    z = plate[0] + v * wp.float64(dt)
    plate[0] = z
    plate[1] = v
    plate[3] = plate[3] + ftx
    plate[4] = plate[4] + ftz
    plate[5] = plate[5] + fbx
    plate[6] = plate[6] + fbz
    plate[7] = plate[7] + z
    plate[8] = plate[8] + v * v
    plate[9] = plate[9] + wp.float64(1.0)
