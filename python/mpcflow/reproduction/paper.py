"""The paper's numbers that the reproduction is compared with (Prohm, Gierlak & Stark 2012)."""

from __future__ import annotations

#: the paper's numbers that a reproduction is compared with (text, Table 1 and figure captions)
PAPER = {
    "slip": "about 1 % of u_max for all Re (Fig. 2 inset)",
    "m": 3.13, "m_fe": 3.28, "m_asymptotic": 4.0,
    "lag_exponent": 1.68,
    "b_exponent_a": -1.75, "b_exponent_re": -0.92, "b_prefactor_printed": 7.84,
    "b_prefactor_read": 0.314,   # 7.84 / 25: the printed b read in the paper's length unit (SPEC §8)
    "table1": [  # dt, lc, n, Re, Ma, Sc, nu (formula ν)
        (0.1, 1.25, 10, 10, 0.10, 8.3, 0.62), (0.1, 1.25, 10, 20, 0.19, 8.3, 0.62),
        (0.1, 1.25, 10, 30, 0.29, 8.3, 0.62), (0.1, 1.00, 10, 40, 0.26, 5.6, 0.42)],
}


#: the paper's fluid at Re = 10-30 (Table 1): cell size, particles per cell, channel radius, formula ν
PAPER_FLUID = {"lc": 1.25, "n": 10.0, "R": 25.0, "nu_formula": 0.62}


#: the paper's Ma per Re (Table 1)
PAPER_MACH = {float(row[3]): row[4] for row in PAPER["table1"]}


