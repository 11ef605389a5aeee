#!/usr/bin/env python3
"""High-precision reference values for crates/model/tests/numerics.rs.

Evaluates the closed forms of SPEC §1–2 with mpmath at 150 significant digits (enough to absorb the
cancellation of the closed forms at |theta| = 1e-15; at theta = 0 the exact limits of SPEC §2 are used), and writes reference.csv with 20 digits.
Regenerate with `python3 crates/model/tests/reference/generate.py` (needs `pip install mpmath`).
Geometry: m = 0.35 kg, L = 0.185 m, g = 9.8 m/s^2, psi = 5.3 rad for the kinematics.
"""
import os
from mpmath import mp, mpf, sin, cos, diff

mp.dps = 150
m, L, g, psi = mpf("0.35"), mpf("0.185"), mpf("9.8"), mpf("5.3")


def l_of(th, r):
    return L / 2 - 0 * r if th == 0 else (L / th - r) * sin(th / 2)


def h_of(th, r):
    if th == 0:
        return -r / 2
    return (L / th - r) * cos(th / 2) / 2 - L / th**2 * sin(th / 2)


def M_of(th, r):
    return m * (r**2 / 4 + h_of(th, r) ** 2 + l_of(th, r) ** 2 / 4)


def G_of(th, r):
    if th == 0:
        return -m * g * r / 2
    return -m * g * (L * sin(th) + r * th**2 * cos(th) - L * th * cos(th)) / (2 * th**2)


def Mprime_of(th, r):
    # M is analytic in theta for fixed r; differentiate the closed form numerically at 150 digits
    # (mpmath picks the step). At theta = 0 the limit M'(0) = -m r L / 12 (SPEC §2: C(0) = -m r L / 24).
    if th == 0:
        return -m * r * L / 12
    return diff(lambda t: M_of(t, r), th)


rows = []
thetas = ["0", "1e-15", "1e-12", "1e-9", "3e-8", "1e-7", "9.99e-7", "1e-5", "1e-3", "0.01", "0.05", "0.1",
          "0.25", "0.5", "0.7", "0.9", "0.999", "1.0", "1.001", "1.2", "1.4", "1.5"]
offsets = ["0", "0.0176035", "0.0212", "0.0361"]
for ts in thetas:
    for sgn in ([1, -1] if ts != "0" else [1]):
        th = sgn * mpf(ts)
        for rs in offsets:
            for rsign in ([1, -1] if ts == "0" else [1]):
                r = (rsign if th == 0 else sgn) * mpf(rs)  # signed offset r_s = sign(theta) r
                l, h, M, G = l_of(th, r), h_of(th, r), M_of(th, r), G_of(th, r)
                Mp = Mprime_of(th, r)
                x = th / 2
                ptop_h = -2 * l * sin(x)  # along d(psi)
                ptop_z = 2 * l * cos(x)
                jt_h = -2 * h * sin(x) - l * cos(x)
                jt_z = 2 * h * cos(x) - l * sin(x)
                vals = [th, r, l, h, M, Mp, G,
                        ptop_h * cos(psi), ptop_h * sin(psi), ptop_z,
                        jt_h * cos(psi), jt_h * sin(psi), jt_z]
                rows.append(",".join(mp.nstr(v, 20, min_fixed=0, max_fixed=0) for v in vals))

out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "reference.csv")
with open(out, "w") as f:
    f.write("theta,r_s,l,h,M,M_prime,G,p_top_x,p_top_y,p_top_z,j_tip_x,j_tip_y,j_tip_z\n")
    f.write("\n".join(rows) + "\n")
print(f"wrote {len(rows)} rows to {out}")
