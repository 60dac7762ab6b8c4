#!/usr/bin/env python3
"""Closed form of the large-deflection cantilever (the elastica) under a dead tip load.

A cantilever of length L, clamped horizontal at s = 0, carries at its free end a force P
perpendicular to its undeformed axis that stays vertical (a dead load). With theta(s) the
tangent's angle below the horizontal, EI theta'' = -P cos(theta), theta(0) = 0, theta'(L) = 0.
Bisshopp & Drucker (1945), with alpha = P L^2 / (E I), theta0 the tip rotation,
k^2 = (1 + sin theta0) / 2 and phi1 = asin(1 / (k sqrt 2)):

    sqrt(alpha) = K(k) - F(phi1, k)                        (fixes theta0)
    x_tip / L   = sqrt(2 sin(theta0) / alpha)              (horizontal projection)
    v / L       = 1 - (2 / sqrt(alpha)) (E(k) - E(phi1, k))  (tip deflection)

and u / L = 1 - x_tip / L the tip's horizontal shortening. The script solves that with
scipy's elliptic integrals (parameter m = k^2) and checks it against a direct shooting
solution of the ODE (to ~1e-12). Used by examples/elastica.toml and
examples/study-accuracy.toml (docs/ACCURACY.md).

    scripts/elastica_exact.py [ALPHA ...]      (default: 2)

Needs numpy and scipy (python3-scipy; on this machine /usr/bin/python3 has them).
"""
import sys

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc


def bisshopp_drucker(alpha):
    """(theta0, u/L, v/L) from the elliptic integrals."""
    sa = np.sqrt(alpha)

    def parts(theta0):
        m = (1.0 + np.sin(theta0)) / 2.0
        return m, np.arcsin(1.0 / np.sqrt(2.0 * m))

    def residual(theta0):
        m, phi1 = parts(theta0)
        return ellipk(m) - ellipkinc(phi1, m) - sa

    theta0 = brentq(residual, 1e-12, np.pi / 2 - 1e-12, xtol=1e-15, rtol=1e-15)
    m, phi1 = parts(theta0)
    x = np.sqrt(2.0 * np.sin(theta0) / alpha)
    v = 1.0 - 2.0 / sa * (ellipe(m) - ellipeinc(phi1, m))
    return theta0, 1.0 - x, v


def shooting(alpha):
    """The same by integrating theta'' = -alpha cos(theta) on s in [0, 1] (L = 1)."""

    def rhs(_s, y):
        return [y[1], -alpha * np.cos(y[0]), np.cos(y[0]), np.sin(y[0])]

    def end(c):
        return solve_ivp(rhs, [0.0, 1.0], [0.0, c, 0.0, 0.0], rtol=1e-12, atol=1e-14).y[:, -1]

    c = brentq(lambda c: end(c)[1], 1e-9, alpha + 1.0, xtol=1e-14)
    theta0, _, x, v = end(c)
    return theta0, 1.0 - x, v


def main():
    alphas = [float(a) for a in sys.argv[1:]] or [2.0]
    for alpha in alphas:
        t, u, v = bisshopp_drucker(alpha)
        ts, us, vs = shooting(alpha)
        diff = max(abs(t - ts), abs(u - us), abs(v - vs))
        print(f"P L^2/EI = {alpha:g}: tip rotation {t:.10f} rad, u/L = {u:.10f}, "
              f"v/L = {v:.10f} (shooting agrees to {diff:.1e})")
        if diff > 1e-9:
            sys.exit("elliptic integrals and shooting disagree")


if __name__ == "__main__":
    main()
