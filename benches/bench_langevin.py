"""Measured figures of mpcflow.boltzmann: interpolation orders, Langevin sampling tests, speed.

Run: ``PYTHONPATH=python python benches/bench_langevin.py [--quick]``

Prints (1) the convergence order of U(r) and log P(r) for the three interpolations of an analytic
lift force ``f = k r (1 - r/r_eq) - A/(c - r) + A/c``, (2) χ² and KS p-values of the Langevin
stationary radii against the Boltzmann P(r) and the Maxwellian check for ξ from underdamped to
overdamped, (3) the overdamped mean focusing time against the Smoluchowski value, and (4) the cost
per step and trajectory of the BAOAB integrator.
"""

import argparse
import math
import time

import numpy as np
from scipy import integrate, optimize, stats

from mpcflow.boltzmann import (
    BoltzmannDistribution,
    CrossSectionLangevin,
    LiftForceInterpolant,
    LiftForceTable,
    initial_positions_at_radius,
    overdamped_mean_first_passage_time,
)

K, R_EQ, A_WALL, EPS, R_WALL = 50.0, 0.6, 0.5, 0.05, 1.0
C_POLE = R_WALL + EPS


def force(r):
    return K * r * (1 - r / R_EQ) - A_WALL / (C_POLE - r) + A_WALL / C_POLE


def potential(r):
    return -(K * r**2 / 2 - K * r**3 / (3 * R_EQ) - A_WALL * np.log(C_POLE / (C_POLE - r)) + A_WALL * r / C_POLE)


def table(n):
    r = np.linspace(0, R_WALL, n + 1)
    return LiftForceTable(r, force(r))


def orders():
    x = np.linspace(0, R_WALL, 4001)
    r_star = optimize.brentq(force, 0.3, 0.9)
    z, _ = integrate.quad(lambda r: np.exp(-(potential(r) - potential(r_star))) * 2 * np.pi * r, 0, R_WALL,
                          points=[r_star], limit=400, epsrel=1e-13)
    exact_log_p = -potential(x) - (math.log(z) - potential(r_star))
    sizes = [10, 20, 40, 80, 160, 320]
    print("1. max error vs table intervals N (orders log2 e_N/e_2N)")
    for method in ("linear", "pchip", "cubic"):
        err_u, err_p = [], []
        for n in sizes:
            lift = LiftForceInterpolant(table(n), R_WALL, method)
            err_u.append(np.max(np.abs(lift.potential(x) - potential(x))))
            err_p.append(np.max(np.abs(BoltzmannDistribution(lift, 1.0).log_pdf(x) - exact_log_p)))
        for name, err in (("U", err_u), ("log P", err_p)):
            err = np.array(err)
            print(f"   {method:6s} {name:5s} errors {np.array2string(err, precision=2)}  orders "
                  f"{np.array2string(np.log2(err[:-1] / err[1:]), precision=2)}")


def sampling(n_traj):
    print(f"2. Langevin stationary radii vs Boltzmann ({n_traj} independent trajectories, dt = 0.01)")
    tab = table(40).with_zero_axis_force()
    omega = math.sqrt(K)
    for ratio in (0.05, 2.0, 50.0):
        friction = ratio * omega
        lang = CrossSectionLangevin(tab, mass=1.0, friction=friction, kBT=1.0, r_wall=R_WALL, dt=0.01)
        n_steps = int(10 * max(1 / friction, friction / K) / lang.dt)
        start = time.perf_counter()
        run = lang.run(n_steps, initial_positions_at_radius(0.3, n_traj, rng=1), rng=2, save_every=n_steps)
        elapsed = time.perf_counter() - start
        radii = run.radii()[-1]
        dist = lang.boltzmann()
        edges = np.interp(np.linspace(0, 1, 21), dist.cdf(dist.r_grid), dist.r_grid)
        edges[0], edges[-1] = 0, R_WALL
        observed = np.histogram(radii, edges)[0]
        expected = dist.bin_probabilities(edges)
        chi2 = stats.chisquare(observed, expected * observed.sum() / expected.sum())
        ks = stats.kstest(radii, dist.cdf)
        v = run.velocities[-1].ravel()
        print(f"   ξ/(Mω) = {ratio:5.2f}: steps {n_steps:5d}  χ²(19) = {chi2.statistic:6.2f} p = {chi2.pvalue:.3f}  "
              f"KS p = {ks.pvalue:.3f}  <v²>M/kBT = {v.var():.4f} ± {math.sqrt(2 / v.size):.4f}  "
              f"KS(v) p = {stats.kstest(v, 'norm').pvalue:.3f}  ({elapsed:.1f} s, "
              f"{elapsed / n_steps / n_traj * 1e9:.0f} ns per step and trajectory; ω_max dt = "
              f"{2 * lang.dt / lang.dt_max:.3f})")


def focusing(n_traj):
    print(f"3. overdamped focusing time ({n_traj} trajectories, ξ = 200, dt = 0.002)")
    tab = table(40).with_zero_axis_force()
    lang = CrossSectionLangevin(tab, mass=1.0, friction=200.0, kBT=1.0, r_wall=R_WALL, dt=0.002)
    dist = lang.boltzmann()
    annulus = (dist.peak.r_minus_half, dist.peak.r_plus_half)
    for r0, target in ((0.1, annulus[0]), (0.97, annulus[1])):
        res = lang.first_passage_times(initial_positions_at_radius(r0, n_traj, rng=3), annulus, 500.0, rng=4)
        ref = overdamped_mean_first_passage_time(dist, 200.0, r0, target)
        print(f"   r0 = {r0}: simulated {res.mean:.3f} ± {res.standard_error:.3f}, Smoluchowski {ref:.3f} "
              f"(annulus {annulus[0]:.3f}..{annulus[1]:.3f}, reached {res.reached_fraction:.2f})")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer trajectories")
    args = parser.parse_args()
    orders()
    sampling(3000 if args.quick else 20000)
    focusing(500 if args.quick else 2000)


if __name__ == "__main__":
    main()
