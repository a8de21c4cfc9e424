"""Coefficients of the arctangent polynomial in crates/neck/src/passive.rs.

atan(y) = y P(y^2) for |y| <= tan(pi/8), P of degree 12 in z = y^2, from a Chebyshev
interpolation of atan(sqrt z) / sqrt z on [0, tan(pi/8)^2] at 50 digits (mpmath), rounded to
f64. Prints the coefficients from the highest power down and the largest relative error of the
rounded polynomial, evaluated in f64 by Horner's rule, against mpmath on a dense grid.

    python3 crates/neck/scripts/atan_coefficients.py
"""

import mpmath as mp

mp.mp.dps = 50
Z_MAX = (mp.sqrt(2) - 1) ** 2


def f(z):
    if z == 0:
        return mp.mpf(1)
    r = mp.sqrt(z)
    return mp.atan(r) / r


coefficients, _ = mp.chebyfit(f, [0, Z_MAX], 13, error=True)
rounded = [float(c) for c in coefficients]
worst = 0.0
for i in range(1, 20001):
    y = float(mp.tan(mp.pi / 8)) * i / 20000
    z = y * y
    p = 0.0
    for c in rounded:
        p = p * z + c
    exact = mp.atan(y)
    worst = max(worst, float(abs((y * p - exact) / exact)))
for c in rounded:
    print(repr(c))
print("largest relative error in f64:", worst)
