#!/usr/bin/env python3
"""The paper's alpha_c,D(beta), worked out from its Table DYN_omega and Eq. alfac_sym, and the
Psi curves of Eq. alfac (Fig. figLoad b), for the paper's frame parameters (Tables tabMecPar,
tabGeomPar; the defaults of rubble's [frame] generator).

Eq. alfac_sym (symmetric reinforcement, failure in section A, moment q L^2 / 3):
    [Q + (G_d + lambda_s alpha L gamma_c) g] varpi L^3 / 3 = DYN B^y,
    B^y = t_s rho_b A h f_y = t_s rho_b delta_b lambda_b^3 L^3 f_y alpha^3   (Eq. BY, t_s = 1/2).
The paper prints the right-hand side without L^3; B^y of Eq. BY has it (the equation is then
dimensionally consistent), so it is kept here. Eq. alfac (asymmetric, failure in B_A, moment
q L^2 / 6, yield moment Psi B^y) is the same with L^3/3 -> L^3/6 and B^y -> Psi B^y.

Usage: scripts/paper_boundaries.py [--psi 1,0.5,0.25] [--csv OUT.csv]
"""
import argparse
import sys

# The paper's values (rubble's FrameParams defaults, rubble/engine/scene.hpp in engine/records).
Q = 667.0          # live load [N/m^2]
G_D = 285.0        # dead load [kg/m^2]
LAMBDA_S = 0.02    # slab thickness / L / alpha
LAMBDA_B = 0.1     # beam height / L / alpha
DELTA_B = 2.0 / 3  # beam width / height
RHO_B = 0.0058     # beam reinforcement ratio
GAMMA_C = 2500.0   # concrete density [kg/m^3]
F_Y = 440e6        # steel yield stress [N/m^2]
T_S = 0.5          # fraction of the reinforcement in tension, beams
L = 4.0            # bay [m]
G = 9.81
# Table DYN_omega
DYN_OMEGA = {0.0: 0.85, 0.2: 5.00, 0.4: 6.60, 0.6: 8.20, 0.8: 9.80}


def alpha_c(dyn_omega, psi=1.0):
    """The larger root of section A (symmetric law) and section B_A (Psi B^y, q L^2 / 6): the
    section that fails first governs (for Psi >= 1/2 that is A, whatever Psi)."""
    a = root(dyn_omega, 1.0, 3.0)
    return a if psi >= 1.0 else max(a, root(dyn_omega, psi, 6.0))


def root(dyn_omega, psi, k):
    """Root in alpha of load(alpha) * L^3 / k = dyn_omega * Psi * B^y(alpha), bisected."""

    def f(a):
        load = Q + (G_D + LAMBDA_S * a * L * GAMMA_C) * G
        by = T_S * RHO_B * DELTA_B * LAMBDA_B ** 3 * L ** 3 * F_Y * a ** 3
        return dyn_omega * psi * by - load * L ** 3 / k

    lo, hi = 0.01, 10.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--psi", default="1", help="comma-separated Psi values (1 = symmetric)")
    ap.add_argument("--csv", help="write beta,psi,alpha_c_D rows here")
    a = ap.parse_args()
    psis = [float(x) for x in a.psi.split(",")]
    rows = [(b, p, alpha_c(d, p)) for p in psis for b, d in DYN_OMEGA.items()]
    out = open(a.csv, "w") if a.csv else sys.stdout
    out.write("beta,psi,alpha_c_D\n")
    for b, p, ac in rows:
        out.write(f"{b:g},{p:g},{ac:.4f}\n")


if __name__ == "__main__":
    main()
