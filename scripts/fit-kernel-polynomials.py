#!/usr/bin/env python3
"""Fits the float kernel's exp polynomial (core/src/surface_kernel.cpp) and prints its errors.

e^r on [-ln 2 / 2, ln 2 / 2] is written 1 + r + r^2 P(r), with P of degree 4 fitted to
(e^r - 1 - r) / r^2 for the least maximum relative error (ReduceExp). Fitting the tail relative
to itself keeps it accurate near r = 0, so that gamma(2, s) = 1 - e^-s (1 + s), which the kernel
takes as s^2 (1 - P(-s) (1 + s)) where e^-s needs no scaling, inherits no cancellation.

A near-minimax fit by Lawson's iteratively reweighted least squares. The errors printed are those
of the polynomial evaluated in float32 as the kernel does, fused multiply-adds included, against
float64 references. Needs numpy (Debian: python3-numpy).
"""
import math

import numpy as np

F32 = np.float32


def lawson_fit(x, basis, target, scale, iterations=300):
    """Coefficients c minimising max |basis @ c - target| / scale."""
    a = basis / scale[:, None]
    b = target / scale
    weights = np.full(x.size, 1.0 / x.size)
    for _ in range(iterations):
        root = np.sqrt(weights)
        c, *_ = np.linalg.lstsq(a * root[:, None], b * root, rcond=None)
        error = np.abs(a @ c - b)
        weights *= error
        weights /= weights.sum()
    return c


def fma(a, b, c):
    """a * b + c rounded once to float32 (the float64 product of two floats is exact)."""
    return F32(a.astype(np.float64) * b.astype(np.float64) + c.astype(np.float64))


def main():
    half_ln2 = math.log(2) / 2
    r = np.linspace(-half_ln2, half_ln2, 40001)
    r = r[np.abs(r) > 1e-6]
    tail = (np.expm1(r) - r) / r**2
    basis = np.vstack([r**k for k in range(5)]).T
    c = [F32(v) for v in lawson_fit(r, basis, tail, tail)]
    print("exp: 1 + r + r^2 (c2 + c3 r + c4 r^2 + c5 r^3 + c6 r^4), c2..c6 =",
          [float(v) for v in c])

    rf = np.linspace(-half_ln2, half_ln2, 400001).astype(F32)

    def full(value):
        return np.full(rf.shape, value, dtype=F32)

    r2 = F32(rf * rf)
    p23 = fma(full(c[1]), rf, full(c[0]))
    p45 = fma(full(c[3]), rf, full(c[2]))
    p_tail = fma(fma(full(c[4]), r2, p45), r2, p23)
    p = fma(r2, p_tail, F32(rf + F32(1)))
    exact = np.exp(rf.astype(np.float64))
    print("  e^r: max relative error in float:", np.max(np.abs(p - exact) / exact))

    # gamma(2, s) for s = -r where the exp needs no scaling.
    small = rf < 0
    s = -rf[small]
    g2 = F32(r2[small] * fma(-p_tail[small], F32(s + F32(1)), full(1)[small]))
    s64 = s.astype(np.float64)
    g2_exact = -np.expm1(-s64) - np.exp(-s64) * s64
    print("  gamma(2, s), s < ln 2 / 2: max relative error in float:",
          np.max(np.abs(g2 - g2_exact) / g2_exact))


if __name__ == "__main__":
    main()
