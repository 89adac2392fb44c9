"""The external force: a sampled signal evaluated at any RK stage time."""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def catmull_rom_poly(samples: wp.array2d[wp.float64], case: wp.int32, t: wp.float64, rate: wp.float64):
    """Cubic of the interval holding ``t`` [s] on the grid ``t_k = k / rate`` [Hz]: returns
    ``(a, b, c, d, s, inside)`` with the value ``((a s + b) s + c) s + d`` at the fraction ``s`` of the
    interval (stencil ``k-1..k+2`` clamped to the record) and ``inside`` = 0 outside the record."""
    zero = wp.float64(0.0)
    n = samples.shape[1]
    u = t * rate
    if u < zero or u > wp.float64(n - 1):
        return zero, zero, zero, zero, zero, zero
    k = wp.int32(wp.floor(u))
    if k > n - 2:
        k = n - 2
    p0 = samples[case, wp.max(k - 1, 0)]
    p1 = samples[case, k]
    p2 = samples[case, k + 1]
    p3 = samples[case, wp.min(k + 2, n - 1)]
    half = wp.float64(0.5)
    a = -half * p0 + wp.float64(1.5) * p1 - wp.float64(1.5) * p2 + half * p3
    b = p0 - wp.float64(2.5) * p1 + wp.float64(2.0) * p2 - half * p3
    c = -half * p0 + half * p2
    return a, b, c, p1, u - wp.float64(k), wp.float64(1.0)


@wp.func
def catmull_rom(samples: wp.array2d[wp.float64], case: wp.int32, t: wp.float64, rate: wp.float64):
    """Value at time ``t`` [s] of the signal ``samples[case, k]`` given at ``t_k = k / rate``
    (``rate`` [Hz]) by uniform Catmull-Rom cubic interpolation; zero outside the record.

    The NumPy reference is :func:`warpdamp.drive.interpolate_catmull_rom`.
    """
    a, b, c, d, s, inside = catmull_rom_poly(samples, case, t, rate)
    return (((a * s + b) * s + c) * s + d) * inside


@wp.func
def catmull_rom_rate(samples: wp.array2d[wp.float64], case: wp.int32, t: wp.float64, rate: wp.float64):
    """Time derivative [unit/s] of :func:`catmull_rom` at ``t`` (zero outside the record)."""
    a, b, c, d, s, inside = catmull_rom_poly(samples, case, t, rate)
    return ((wp.float64(3.0) * a * s + wp.float64(2.0) * b) * s + c) * rate * inside
