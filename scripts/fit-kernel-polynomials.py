#!/usr/bin/env python3
"""Fits the float kernel's polynomials (core/src/surface_kernel.cpp) and prints their errors.

- exp(r) on [-ln 2 / 2, ln 2 / 2] as 1 + r P(r), P of degree 4, for the least maximum relative
  error (ExpNonPositive);
- h(s) = sum_n s^n / (n + 2)! on [0, 0.5] with degree 4, for the least maximum relative error
  (Gamma2SeriesSum: gamma(2, s) = e^-s s^2 h(s)).

Near-minimax fits by Lawson's iteratively reweighted least squares. The errors printed are those
of the polynomials evaluated in float32 as the kernel does (Estrin's scheme for exp, Horner's for
h), against float64 references. Needs numpy (Debian: python3-numpy).
"""
import math

import numpy as np


def lawson_fit(x, basis, target, scale, iterations=200):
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


def series_h(s, terms=30):
    return sum(s**n / float(math.factorial(n + 2)) for n in range(terms))


def main():
    f32 = np.float32
    half_ln2 = math.log(2) / 2

    r = np.linspace(-half_ln2, half_ln2, 20001)
    basis = np.vstack([r ** (k + 1) for k in range(5)]).T
    exp_c = [f32(c) for c in lawson_fit(r, basis, np.exp(r) - 1, np.exp(r))]
    print("exp: 1 + r * (c1 + c2 r + ... + c5 r^4), c1..c5 =", [float(c) for c in exp_c])
    rf = np.linspace(-half_ln2, half_ln2, 400001).astype(f32)
    r2 = f32(rf * rf)
    p45 = f32(exp_c[4] * rf + exp_c[3])
    p23 = f32(exp_c[2] * rf + exp_c[1])
    p01 = f32(exp_c[0] * rf + f32(1))
    p = f32(f32(f32(p45 * r2 + p23) * r2) + p01)
    exact = np.exp(rf.astype(np.float64))
    print("  max relative error in float:", np.max(np.abs(p - exact) / exact))

    s = np.linspace(0, 0.5, 20001)
    h = series_h(s)
    basis = np.vstack([s**k for k in range(5)]).T
    h_c = [f32(c) for c in lawson_fit(s, basis, h, h)]
    print("h: c0 + c1 s + ... + c4 s^4, c0..c4 =", [float(c) for c in h_c])
    sf = np.linspace(0, 0.5, 400001).astype(f32)
    value = h_c[4]
    for c in reversed(h_c[:4]):
        value = f32(value * sf + c)
    exact = series_h(sf.astype(np.float64))
    print("  max relative error in float:", np.max(np.abs(value - exact) / exact))


if __name__ == "__main__":
    main()
