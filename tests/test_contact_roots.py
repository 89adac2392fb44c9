"""The CUDA roots and reciprocal of the contact law (``kernels/contact.py``: a float32 ``.approx`` seed, two float64
Newton steps) by exact emulation: the same operation sequence, each fused multiply-add rounded once (exact
rationals), from seeds at the PTX approximations' worst relative error (2^-22, twice that for the chained x^-1/4) either way; the results against
correctly rounded references computed to 50 digits. The CPU backend runs the plain ``1/sqrt`` forms, so this is
where the CUDA sequence is checked without a GPU."""

import math
import re
from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np
import pytest

from warpdamp.kernels import contact

getcontext().prec = 50


def _fma(a: float, b: float, c: float) -> float:
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def _seeds(approx: float, err: float = 2.0**-22):
    # the float32 approximation off by up to ``err`` relative either way, rounded to float32
    return [float(np.float32(approx * (1.0 + k * err))) for k in (-1, 0, 1)]


def _rsqrt(x: float, y: float) -> float:
    for _ in range(2):
        e = _fma(-x * y, y, 1.0)
        y = _fma(0.5 * y, e, y)
    return y


def _rqrt(x: float, u: float) -> float:
    for _ in range(2):
        u2 = u * u
        e = _fma(-x * u2, u2, 1.0)
        u = _fma(0.25 * u, e, u)
    return u


def _recip(x: float, y: float) -> float:
    for _ in range(2):
        e = _fma(-x, y, 1.0)
        y = _fma(y, e, y)
    return y


def test_the_emulation_follows_the_native_code():
    """The emulated sequences are the ones in the CUDA branches (two Newton steps each, the same updates)."""
    flat = {k: re.sub(r"\s+", "", getattr(contact, k)) for k in ("_RSQRT", "_RQRT", "_RCP")}
    assert flat["_RSQRT"].count("e=fma(-x*y,y,1.0);") == 2 and flat["_RSQRT"].count("fma(0.5*y,e,y)") == 2
    assert flat["_RQRT"].count("e=fma(-x*u2,u2,1.0);") == 2 and flat["_RQRT"].count("fma(0.25*u,e,u)") == 2
    assert flat["_RCP"].count("e=fma(-x,y,1.0);") == 2 and flat["_RCP"].count("fma(y,e,y)") == 2


@pytest.mark.parametrize("name", ["rsqrt", "rqrt", "recip"])
def test_cuda_roots_within_one_ulp(name):
    """Over 400 arguments log-uniform in 1e-30 .. 1e30 (overlaps ~1e-9 m, squared distances ~1e-5 m^2, masses
    ~1e-6 kg and stiffness products all lie inside), every seed gives the correctly rounded value within 1 ulp."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for x in 10.0 ** rng.uniform(-30, 30, 400):
        x = float(x)
        d = Decimal(x)
        if name == "rsqrt":
            ref, approx, f = float(1 / d.sqrt()), 1.0 / math.sqrt(x), _rsqrt
        elif name == "rqrt":  # two chained approximations (sqrt, then rsqrt): twice the seed error
            ref, approx, f = float(1 / d.sqrt().sqrt()), x**-0.25, _rqrt
        else:
            ref, approx, f = float(1 / d), 1.0 / x, _recip
        for seed in _seeds(approx, 2.0**-21 if name == "rqrt" else 2.0**-22):
            worst = max(worst, abs(f(x, seed) - ref) / math.ulp(ref))
    assert worst <= 1.0, worst


def test_one_newton_step_would_not_do():
    """The check can fail: a single Newton step from a 2^-22 seed leaves ~2^-44 relative, far over 1 ulp."""
    x = 2.0
    y = float(np.float32((1.0 / math.sqrt(x)) * (1.0 + 2.0**-22)))
    one = _fma(0.5 * y, _fma(-x * y, y, 1.0), y)
    ref = float(1 / Decimal(x).sqrt())
    assert abs(one - ref) / math.ulp(ref) > 4.0
