"""The Warp Catmull-Rom funcs (drive force and rig histories at stage times) against the NumPy reference."""

import numpy as np
import warp as wp

from warpdamp.drive import interpolate_catmull_rom
from warpdamp.kernels.excitation import catmull_rom, catmull_rom_rate


@wp.kernel
def _eval(samples: wp.array2d[wp.float64], t: wp.array[wp.float64], rate: wp.float64,
          value: wp.array[wp.float64], slope: wp.array[wp.float64]):
    i = wp.tid()
    value[i] = catmull_rom(samples, 1, t[i], rate)
    slope[i] = catmull_rom_rate(samples, 1, t[i], rate)


def test_catmull_rom_funcs_match_numpy(device):
    rng = np.random.default_rng(3)
    rate = 400.0
    x = rng.standard_normal((2, 50))
    t = np.concatenate([rng.uniform(-0.01, 50 / rate, 300), [0.0, 49 / rate]])
    s = wp.array(x, dtype=wp.float64, device=device)
    tt = wp.array(t, dtype=wp.float64, device=device)
    v = wp.zeros(len(t), dtype=wp.float64, device=device)
    d = wp.zeros(len(t), dtype=wp.float64, device=device)
    wp.launch(_eval, dim=len(t), inputs=[s, tt, wp.float64(rate)], outputs=[v, d], device=device)
    np.testing.assert_allclose(v.numpy(), interpolate_catmull_rom(x[1], rate, t), rtol=1e-12, atol=1e-12)
    # the rate is the derivative of the interpolant (central differences away from the knots)
    h = 1e-7
    inside = (t > h) & (t < 49 / rate - h) & (np.abs(t * rate - np.round(t * rate)) > 1e-3)
    fd = (interpolate_catmull_rom(x[1], rate, t + h) - interpolate_catmull_rom(x[1], rate, t - h)) / (2 * h)
    np.testing.assert_allclose(d.numpy()[inside], fd[inside], rtol=1e-5, atol=1e-6 * rate)
    assert np.all(d.numpy()[t < 0] == 0.0) and np.all(v.numpy()[t < 0] == 0.0)
