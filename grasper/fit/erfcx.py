#!/usr/bin/env python3
"""The coefficients of `ERFCX_IN_V` in grasper/src/lane_math.rs.

erfcx(y) = erfc(y)·exp(y²) for y in [0, 6.1], as a polynomial in
v = t·scale + offset in [−1, 1], t = 2/(2 + y): a Chebyshev fit of degree 19
(mpmath's chebyfit, 50 digits). Prints scale, offset, the fit's error and the
coefficients, the highest degree first. Needs mpmath (pip install mpmath).
"""
import mpmath as mp

mp.mp.dps = 50
Y_MAX = mp.mpf(6.1)  # the double nearest 6.1, as in lane_math.rs
T_MIN = 2 / (2 + Y_MAX)
SCALE = 2 / (1 - T_MIN)
OFFSET = -(1 + T_MIN) / (1 - T_MIN)


def erfcx_of_v(v):
    t = (v - OFFSET) / SCALE
    y = 2 / t - 2
    return mp.erfc(y) * mp.exp(y * y)


coefficients, error = mp.chebyfit(erfcx_of_v, [-1, 1], 20, error=True)
print("scale", repr(float(SCALE)), "offset", repr(float(OFFSET)))
print("fit error", mp.nstr(error, 3))
for c in coefficients:
    print(repr(float(c)))
