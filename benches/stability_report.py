"""Stability matrix (issue 9): run every stiff or extreme case, check its invariants, write
docs/stability.md.

    python3 benches/stability_report.py                      # all cases, ~55 min on 2 cores
    python3 benches/stability_report.py --long-steps 100000  # shorter long run
    python3 benches/stability_report.py --only long-run,nan  # a subset (prefix match on keys)

Every case is a function returning a `CaseResult`: its checks (name, figure, pass/fail), the clear
error it gave if an error is the expected outcome, or the unexpected exception. The same functions
are run by ``pytest -m stability`` (tests/test_stability.py), which asserts that each case passes or
— for known engine limitations — that it still shows the recorded finding.

Invariants checked on every channel run (`channel_invariants`):
  * particle count unchanged; every fluid particle at r < R, 0 <= z < L; all state finite;
  * no fluid particle inside the sphere; the sphere's centre at r <= R - a;
  * total momentum balance: fluid + sphere + wall uptake (bounce, ghosts) + wall contact of the
    sphere + momentum removed by the constraint = initial + body-force impulse N m g Δt · steps
    + external force on the sphere · Δt · steps (to rounding, 1e-9 of the thermal momentum scale);
  * local temperature (velocity variance about the mean axial velocity of each radial bin) ~ kBT.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import sys
import time
import traceback
import warnings
from typing import Callable, List, Optional

import numpy as np

import mpcflow
from mpcflow import Fluid, Params
from mpcflow import boltzmann as bz
from mpcflow import params as design
from mpcflow.poiseuille import design_params, parabolic_velocities, run_poiseuille
from mpcflow.stats import blocking_analysis

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(ROOT, "docs", "stability.md")


# ----------------------------------------------------------------------------------------------
# result containers


@dataclasses.dataclass
class Check:
    name: str
    figure: str
    ok: Optional[bool]  # None: informational (reported, not judged)


@dataclasses.dataclass
class CaseResult:
    key: str
    title: str
    setup: str
    checks: List[Check] = dataclasses.field(default_factory=list)
    error: str = ""  # the clear error the case gave (expected) or the unexpected exception
    expected_error: bool = False
    finding: str = ""  # a known engine limitation this case documents
    seconds: float = 0.0

    def check(self, name, figure, ok):
        self.checks.append(Check(name, figure, None if ok is None else bool(ok)))
        return ok

    @property
    def passed(self):
        if self.error and not self.expected_error:
            return False
        return all(c.ok is not False for c in self.checks)

    @property
    def outcome(self):
        if self.finding:
            return "FINDING" if not self.passed else "pass (finding)"
        if self.error and self.expected_error and self.passed:
            return "clear error"
        return "pass" if self.passed else "FAIL"

    def failures(self):
        out = [f"{c.name}: {c.figure}" for c in self.checks if c.ok is False]
        if self.error and not self.expected_error:
            out.append(self.error)
        return out


def _fmt(x, digits=3):
    return f"{x:.{digits}g}"


def _pm(x, e, digits=3):
    return f"{x:.{digits}g} ± {e:.2g}"


def _err(e):
    return f"{type(e).__name__}: {e}"


# ----------------------------------------------------------------------------------------------
# channel invariants


class Ledger:
    """Initial state and the integrated drive of a channel run, for the momentum balance."""

    def __init__(self, fl: Fluid):
        self.fl = fl
        self.n0 = fl.particle_count
        c = fl.colloid()
        self.p0 = fl.momentum() + (c["mass"] * c["velocity"] if c else 0.0)
        self.steps0 = fl.steps_done
        up = fl.wall_uptake()
        self.up0 = up["bounce"] + up["ghosts"]
        self.rec0 = self._rec()

    def _rec(self):
        if self.fl.colloid() is None:
            return np.zeros(3)
        r = self.fl.colloid_record()
        return r["wall_contact"] + r["constraint_momentum"]

    def residual(self):
        """|balance| and the scale it is compared with."""
        fl = self.fl
        steps = fl.steps_done - self.steps0
        p = fl.params
        c = fl.colloid()
        total = fl.momentum() + (c["mass"] * c["velocity"] if c else 0.0)
        up = fl.wall_uptake()
        drive = np.array([0.0, 0.0, fl.particle_count * p.m * fl.body_force[2] * p.dt * steps])
        if c is not None:
            drive = drive + c["force"] * p.dt * steps
        bal = total + (up["bounce"] + up["ghosts"] - self.up0) + (self._rec() - self.rec0) - self.p0 - drive
        scale = fl.particle_count * math.sqrt(p.m * p.kbt) * math.sqrt(max(steps, 1)) + np.abs(drive).sum()
        return float(np.linalg.norm(bal)), float(scale)


def local_temperature(fl: Fluid, bins=None):
    """Count-weighted mean over radial bins of the velocity variance about each bin's mean v_z."""
    bins = bins or max(int(round(fl.radius / fl.params.lc)), 2)
    h = fl.radial_profile(bins)
    c = h[:, 0]
    ok = c > 1
    t = (h[ok, 3] + h[ok, 2] - h[ok, 1] ** 2 / c[ok]) / (3.0 * (c[ok] - 1))
    return float(np.sum(t * c[ok]) / np.sum(c[ok])) * fl.params.m


def nearest_fluid_distance(fl: Fluid):
    c = fl.colloid()
    d = fl.positions() - c["position"]
    d[:, 2] -= fl.length * np.round(d[:, 2] / fl.length)
    return float(np.sqrt((d**2).sum(axis=1)).min())


class Watch:
    """Worst values of the geometric invariants over the snapshots of a run."""

    def __init__(self, fl: Fluid):
        self.fl = fl
        self.max_fluid_r = 0.0
        self.z_ok = True
        self.finite = True
        self.min_gap_sphere = math.inf  # nearest fluid distance - a
        self.max_colloid_r = 0.0
        self.temps = []
        self.snapshots = 0

    def look(self, temperature=True):
        fl = self.fl
        x, v = fl.positions(), fl.velocities()
        self.finite &= bool(np.isfinite(x).all() and np.isfinite(v).all())
        self.max_fluid_r = max(self.max_fluid_r, float(np.hypot(x[:, 0], x[:, 1]).max()))
        self.z_ok &= bool(x[:, 2].min() >= 0 and x[:, 2].max() < fl.length)
        c = fl.colloid()
        if c is not None:
            self.finite &= bool(np.isfinite(c["position"]).all() and np.isfinite(c["velocity"]).all())
            self.max_colloid_r = max(self.max_colloid_r, float(np.hypot(*c["position"][:2])))
            self.min_gap_sphere = min(self.min_gap_sphere, nearest_fluid_distance(fl) - c["radius"])
        if temperature:
            self.temps.append(local_temperature(fl))
        self.snapshots += 1


def channel_invariants(res: CaseResult, fl: Fluid, ledger: Ledger, watch: Watch, n0=None,
                       temperature_tol=0.05):
    R = fl.radius
    res.check("particle count", f"{fl.particle_count} (start {ledger.n0})", fl.particle_count == ledger.n0)
    res.check("state finite", f"{watch.snapshots} snapshots", watch.finite)
    res.check("fluid inside channel", f"max r/R = {watch.max_fluid_r / R:.12f}; z in [0, L)",
              watch.max_fluid_r < R and watch.z_ok)
    c = fl.colloid()
    if c is not None:
        a = c["radius"]
        res.check("sphere inside channel", f"max r_c = {watch.max_colloid_r:.6g} <= R - a = {R - a:.6g}",
                  watch.max_colloid_r <= R - a + 1e-9)
        res.check("no fluid in sphere", f"min |x - X| - a = {watch.min_gap_sphere:.3g}",
                  watch.min_gap_sphere >= -1e-12 * a)
    bal, scale = ledger.residual()
    res.check("momentum balance", f"|Δ| = {bal:.2e} (scale {scale:.2e}, {bal / scale:.1e})",
              bal <= 1e-9 * scale)
    if watch.temps:
        t = np.array(watch.temps)
        kbt = fl.params.kbt
        res.check("local temperature", f"{t.mean():.4f} (min {t.min():.4f}, max {t.max():.4f}) kBT = {kbt:g}",
                  abs(t.mean() / kbt - 1) < temperature_tol)


def channel_with_colloid(reynolds, R, L, a, r0, mode, lc=1.0, dt=0.1, n=10.0, rule="at+a", seed=1,
                         threads=None, parabola=True):
    d = design.evaluate_parameters(reynolds, radius=R, lc=lc, dt=dt, n=n, rule=rule, length=L)
    fl = Fluid.channel(design_params(d), radius=R, length=L, seed=seed, rule=rule, body_force=d.body_force,
                       threads=threads)
    if parabola:
        fl.set_velocities(parabolic_velocities(fl, d.max_velocity))
    if a:
        fl.add_colloid(a, position=(r0, 0.0, 0.5 * L), mode=mode)
        fl.set_colloid_motion((0.0, 0.0, d.max_velocity * (1 - (r0 / R) ** 2) if parabola else 0.0))
    return fl, d


def run_and_watch(fl, steps, every, watch=None, temperature=True):
    watch = watch or Watch(fl)
    watch.look(temperature)
    done = 0
    while done < steps:
        k = min(every, steps - done)
        fl.step(k)
        done += k
        watch.look(temperature)
    return watch


# ----------------------------------------------------------------------------------------------
# cases: Reynolds number


def case_low_re_constrained(reynolds, steps=40000, seed=11):
    """A constrained sphere at low Re: the lift must vanish within its error."""
    R, L, a_over_R, r_over_R = 5.0, 10.0, 0.3, 0.4
    res = CaseResult(f"re{reynolds:g}-constrained", f"Re = {reynolds:g}, constrained sphere",
                     f"R = {R:g}, L = {L:g}, lc = 1, Δt = 0.1, n = 10, a/R = {a_over_R}, r/R = {r_over_R}, "
                     f"{steps} steps in blocks of 100")
    fl, d = channel_with_colloid(reynolds, R, L, a_over_R * R, r_over_R * R, "constrained", seed=seed)
    ledger = Ledger(fl)
    watch = Watch(fl)
    watch.look()
    block = 100
    lift, vz = [], []
    last_r, last_z = 0.0, 0.0
    for b in range(steps // block):
        fl.step(block)
        rec = fl.colloid_record()
        lift.append((rec["radial"] - last_r) / (block * d.dt))
        vz.append((rec["displacement"][2] - last_z) / (block * d.dt))
        last_r, last_z = rec["radial"], rec["displacement"][2]
        if b % 40 == 0:
            watch.look()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fb, vb = blocking_analysis(np.array(lift)), blocking_analysis(np.array(vz))
    rho = design_params(d).density
    # the paper's scaling f = ρν² Re² (a/R)^3 f_g with f_g = O(1) sets the physical lift scale
    scale = rho * d.viscosity**2 * reynolds**2 * a_over_R**3
    res.check("lift zero within error", f"f = {_pm(fb.mean, fb.error)} (|f|/σ = {abs(fb.mean) / fb.error:.2f})",
              abs(fb.mean) < 3 * fb.error)
    res.check("lift scale vs noise", f"ρν²Re²(a/R)³ = {scale:.2g} vs σ_f = {fb.error:.2g} "
              f"(ratio {scale / fb.error:.2g})", None)
    u_r = d.max_velocity * (1 - r_over_R**2)
    res.check("axial velocity", f"v_z = {_pm(vb.mean, vb.error)}, u(r) = {u_r:.3g}",
              np.isfinite(vb.mean) and abs(vb.mean - u_r) < 4 * vb.error + 0.05 * u_r)
    c = fl.colloid()
    res.check("radial position held", f"r = {np.hypot(*c['position'][:2]):.12g} (set {r_over_R * R:g})",
              abs(np.hypot(*c["position"][:2]) - r_over_R * R) < 1e-9)
    channel_invariants(res, fl, ledger, watch)
    return res


def _stratified_starts(r_acc, runs):
    """Start radii r_i = r_acc √((i + ½)/N), i = 0 … N − 1: one per stratum of equal area, so that the
    N runs start together in the uniform-per-area distribution. Runs all started at one radius
    over-sample it for as long as the sphere takes to cross its room (thousands of steps): at Re = 1,
    12 runs of 120 000 steps started at r = 0.5 r_acc held the sphere in the start bin 0.238 ± 0.007
    and in the outer bin 0.158 ± 0.008 of the time in their first halves, 0.210 and 0.187 in their
    second halves (the finding of session 11, an artefact of the start)."""
    return [r_acc * math.sqrt((i + 0.5) / runs) for i in range(runs)]


def _in_pairs(tasks):
    """The results of the zero-argument `tasks`, in their order, run two at a time on threads (each
    simulation has one thread of its own; the engine releases the GIL while it steps). The results
    do not depend on which thread ran what."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(lambda task: task(), tasks))


def _free_sphere_run(reynolds, R, L, a, steps, seed, r0, every=10):
    """One free-sphere run started at r0 (one thread): the fluid, its ledger and watch (the
    invariants), and r every `every` steps."""
    fl, d = channel_with_colloid(reynolds, R, L, a, r0, "free", seed=seed, threads=1)
    ledger, watch = Ledger(fl), Watch(fl)
    watch.look()
    r = np.empty(steps // every)
    for s in range(r.size):
        fl.step(every)
        x = fl.colloid()["position"]
        r[s] = math.hypot(x[0], x[1])
        if s % 1000 == 0:
            watch.look()
    watch.max_colloid_r = max(watch.max_colloid_r, float(r.max()))
    return fl, ledger, watch, r


def _free_sphere_tasks(reynolds, R, L, a, steps, runs, seed0):
    """`runs` free-sphere runs from stratified starts (run i with seed seed0 + i), as tasks for
    `_in_pairs`."""
    return [lambda i=i, r0=r0: _free_sphere_run(reynolds, R, L, a, steps, seed0 + i, r0)
            for i, r0 in enumerate(_stratified_starts(R - a, runs))]


def _invariants_over_runs(res, out):
    """The channel invariants of every run of `out`, one line per invariant: the first failing run's
    figure, or the last run's when all pass."""
    per_run = []
    for fl, ledger, watch, _ in out:
        scratch = CaseResult("", "", "")
        channel_invariants(scratch, fl, ledger, watch)
        per_run.append(scratch.checks)
    for j, c in enumerate(per_run[0]):
        runs = [checks[j] for checks in per_run]
        bad = [(i, x) for i, x in enumerate(runs) if x.ok is False]
        shown = f"run {bad[0][0]}: {bad[0][1].figure}" if bad else f"all {len(runs)} runs; last: {runs[-1].figure}"
        res.check(c.name, shown, not bad)


def _bin_fractions(u, k=5):
    """Fraction of the samples u = r²/r_acc² in each of k equal-area bins (each run one row)."""
    return np.array([[np.mean((x >= j / k) & (x < (j + 1) / k)) for j in range(k)] for x in u])


def _mean_se(rows):
    """Mean over independent runs (axis 0) and its standard error from their spread."""
    rows = np.asarray(rows, dtype=float)
    return rows.mean(axis=0), rows.std(axis=0, ddof=1) / math.sqrt(rows.shape[0])


def _within(z, runs, sigmas=3.5):
    """Whether every |z| (a deviation over a standard error from the spread of `runs` runs) is as
    likely as a normal deviate within `sigmas`: Student's t with runs − 1 degrees of freedom, as
    the error itself is estimated from a few runs (3.5 σ is |t| < 6.15 for 8 runs, 4.45 for 16)."""
    from scipy import stats

    limit = stats.t.isf(stats.norm.sf(sigmas), runs - 1)
    return bool(np.all(np.abs(z) < limit)), float(limit)


def _uniform_area_test(res, u, label):
    """u: one array of r² / r_acc² per independent run, each uniform on [0, 1] if P(r) is uniform per
    unit area. Errors are the spread of the runs (one run of 120 000 steps holds only some tens of
    independent looks at r, too few for a blocking analysis of its series to be trusted)."""
    k = 5
    frac, frac_se = _mean_se(_bin_fractions(u, k))
    z = (frac - 1 / k) / np.maximum(frac_se, 1e-12)
    parts = ", ".join(f"{f:.3f}±{e:.3f}" for f, e in zip(frac, frac_se))
    ok, limit = _within(z, len(u))
    res.check(f"{label}: P(r) uniform (5 equal-area bins, {len(u)} runs)",
              f"{parts} (expect 0.200; max |z| = {np.abs(z).max():.2f}, limit {limit:.2f})", ok)
    m, m_se = _mean_se([x.mean() for x in u])
    ok, limit = _within((m - 0.5) / m_se, len(u))
    res.check(f"{label}: <r²>/r_acc² = 1/2", f"{_pm(m, m_se)} (|z| = {abs(m - 0.5) / m_se:.2f}, limit {limit:.2f})",
              ok)
    dm, dm_se = _mean_se([x[x.size // 2:].mean() - x[: x.size // 2].mean() for x in u])
    ok, limit = _within(dm / dm_se, len(u), 4.0)
    res.check(f"{label}: no drift (2nd − 1st half)", f"{dm:+.3f} ({dm / dm_se:+.2f} σ, limit {limit:.2f})", ok)


def case_low_re_free(reynolds, steps=120000, runs=16, seed0=21):
    """A free sphere at low Re: its radial distribution is uniform per unit area (the wall lift,
    ∝ Re², shifts the outer bin by about 1 % at Re = 1: case `re3-boltzmann` measures it at Re = 3).

    Independent runs from stratified start radii (`_stratified_starts`); the sphere crosses its room
    about once per 7000 steps (D ≈ 0.01), so the errors come from the spread of the runs (8 runs
    at Re = 0.1 gave an inner bin 0.173 ± 0.012 and a fourth 0.224 ± 0.006: |z| = 3.75 with an error
    taken from 8 values, hence 16 runs and Student's t in `_within`)."""
    R, L, a = 4.0, 8.0, 1.2
    res = CaseResult(f"re{reynolds:g}-free", f"Re = {reynolds:g}, free sphere, P(r)",
                     f"R = {R:g}, L = {L:g}, lc = 1, Δt = 0.1, n = 10, a/R = {a / R:g}, {runs} runs (seeds "
                     f"{seed0}–{seed0 + runs - 1}) of {steps} steps from stratified start radii "
                     f"r_acc √((i + ½)/{runs}), r sampled every 10")
    r_acc = R - a
    out = _in_pairs(_free_sphere_tasks(reynolds, R, L, a, steps, runs, seed0))
    _invariants_over_runs(res, out)
    _uniform_area_test(res, [(r / r_acc) ** 2 for *_, r in out], "free sphere")
    return res


def case_boltzmann_free_vs_constrained(reynolds=3.0, radii=(1.5, 2.2, 2.5, 2.7), lift_steps=150000,
                                       wall_lift_steps=1200000, steps=120000, runs=16, seed0=41):
    """The paper's Fig. 12 in a small channel: the free sphere's P(r) is the Boltzmann distribution
    of the lift force measured on the sphere held at a few radii (SPEC §6; eqs. 14–15). At Re = 3 the
    wall's inertial lift (the sphere pushed inwards, of order ρ γ_w² a⁴ near contact) depletes the
    outer bin by about a tenth, against about 1 % at Re = 1. The point next to the wall runs
    `wall_lift_steps` so that its lift is resolved (−0.61 ± 0.27 after 150 000 steps, −0.53 ± 0.14
    after 600 000, −0.96 ± 0.24 after 200 000 with another seed); it runs on one thread while the
    other takes the short lifts and then the free runs."""
    from mpcflow.colloid import run_constrained

    R, L, a = 4.0, 8.0, 1.2
    r_acc = R - a
    res = CaseResult(f"re{reynolds:g}-boltzmann", f"Re = {reynolds:g}: free P(r) vs Boltzmann of the lift",
                     f"R = {R:g}, L = {L:g}, lc = 1, Δt = 0.1, n = 10, a/R = {a / R:g}; lift of the held "
                     f"sphere at r = {', '.join(map(str, radii))} ({lift_steps} steps each, {wall_lift_steps} at "
                     f"r = {radii[-1]:g}; blocks of 100); "
                     f"{runs} free runs (seeds {seed0}–{seed0 + runs - 1}) of {steps} steps from stratified "
                     f"start radii")

    def lift(i):
        return run_constrained(reynolds, a / R, radii[i] / R, radius=R, length=L, lc=1.0, dt=0.1, n=10.0,
                               seed=seed0 + 100 + i, sample_every=100, threads=1,
                               steps=wall_lift_steps if i == len(radii) - 1 else lift_steps)

    # One queue for both threads: the long wall point first, then the short lifts and the free runs.
    tasks = [lambda i=i: lift(i) for i in reversed(range(len(radii)))]
    done = _in_pairs(tasks + _free_sphere_tasks(reynolds, R, L, a, steps, runs, seed0))
    held, out = done[: len(radii)][::-1], done[len(radii):]
    f = np.array([h.lift_force for h in held])
    df = np.array([h.lift_force_error for h in held])
    res.check("lift of the held sphere", ", ".join(f"f({r:g}) = {_pm(x, e)}" for r, x, e in zip(radii, f, df)),
              bool(np.all(np.isfinite(f)) and np.all(df > 0)))
    res.check("the wall pushes the sphere inwards", f"f({radii[-1]:g}) / σ = {f[-1] / df[-1]:+.1f}",
              f[-1] < -3 * df[-1])
    table = bz.LiftForceTable(np.r_[0.0, radii], np.r_[0.0, f], np.r_[0.0, df])
    model = bz.boltzmann_distribution(table, 1.0, r_acc)
    edges = r_acc * np.sqrt(np.linspace(0.0, 1.0, 6))
    p = model.bin_probabilities(edges)
    rng = np.random.default_rng(seed0)
    p_se = np.std([bz.boltzmann_distribution(table.perturbed(rng), 1.0, r_acc, n_grid=1001).bin_probabilities(edges)
                   for _ in range(200)], axis=0, ddof=1)
    _invariants_over_runs(res, out)
    q, q_se = _mean_se(_bin_fractions([(r / r_acc) ** 2 for *_, r in out]))
    z = (q - p) / np.hypot(p_se, q_se)
    # The free runs' errors come from `runs` runs: Student's t (conservative, the model's error from
    # 200 perturbed tables being well determined).
    ok, limit = _within(z, runs)
    res.check("free P(r) = Boltzmann of the lift (5 equal-area bins)",
              "free " + ", ".join(f"{x:.3f}±{e:.3f}" for x, e in zip(q, q_se)) + "; Boltzmann "
              + ", ".join(f"{x:.3f}±{e:.3f}" for x, e in zip(p, p_se))
              + f" (max |z| = {np.abs(z).max():.2f}, limit {limit:.2f})", ok)
    return res


def case_re40(steps=1500):
    """Re = 40 at lc = 1 (Ma = 0.26): the design and a run of the full-radius channel."""
    res = CaseResult("re40-lc1", "Re = 40, lc = 1 (Ma = 0.26)",
                     f"design for R = 25; run R = 25, L = 4 (short periodic slice), start from the parabola, "
                     f"{steps} steps")
    d = design.evaluate_parameters(40, radius=25.0, lc=1.0, dt=0.1)
    res.check("design Ma, Sc", f"Ma = {d.mach:.3f}, Sc = {d.schmidt:.2f}, ν = {d.viscosity:.4f}",
              abs(d.mach - 0.26) < 0.005 and d.admissible)
    chosen = design.design_channel(40)
    res.check("design_channel(40) picks", f"lc = {chosen.lc:g}, Δt = {chosen.dt:g}, Ma = {chosen.mach:.3f}",
              chosen.lc == 1.0 and chosen.admissible)
    run = run_poiseuille(40, radius=25.0, length=4.0, lc=1.0, dt=0.1, steps=steps, warmup=0,
                         sample_every=10, seed=3)
    f = run.fit
    res.check("u_max kept", f"fit {_pm(f.max_velocity, f.max_velocity_error, 4)} vs design {d.max_velocity:.4f}",
              abs(f.max_velocity / d.max_velocity - 1) < 0.05)
    res.check("measured Ma", f"{f.max_velocity / d.sound_speed:.3f}", f.max_velocity / d.sound_speed < 0.3)
    res.check("wall slip", f"u(R)/u_max = {_pm(f.slip_fraction, f.slip_fraction_error)}",
              abs(f.slip_fraction) < 0.05)
    tf = run.temperature_flatness
    res.check("temperature profile", f"bins {run.temperature.min():.4f} … {run.temperature.max():.4f}",
              np.all(np.abs(run.temperature - 1) < 0.05))
    res.check("density profile", f"bins {run.density.min():.3f} … {run.density.max():.3f} (n = 10)",
              np.all(np.abs(run.density / 10 - 1) < 0.08))
    res.check("all finite", "profile, fit", bool(np.isfinite(run.velocity).all() and np.isfinite(f.max_velocity)))
    res.check("speed", f"{run.particle_steps_per_second / 1e6:.2f} M particle-steps/s ({run.particle_count} particles)", None)
    return res


def case_mach_above_bound():
    """A requested Re whose Ma exceeds 0.3: the design must refuse, or the caller opts in."""
    res = CaseResult("ma-above-0.3", "Re whose Ma > 0.3",
                     "design_channel(Re = 40, lc = 1.25 only); design_channel(Re = 300); opt-in ma_max = 0.4; "
                     "run_constrained at Ma > 0.3")
    try:
        design.design_channel(40, lc_candidates=(1.25,))
        res.check("design_channel(40, lc=1.25) refuses", "no error", False)
    except mpcflow.ParameterError as e:
        msg = str(e)
        res.check("design_channel(40, lc=1.25) refuses", "ParameterError: " + msg.splitlines()[1].strip(),
                  "Ma = 0.387" in msg)
    try:
        d = design.design_channel(300)
        res.check("design_channel(300) refuses", f"chose lc = {d.lc}, Ma = {d.mach:.3f}", d.admissible)
    except mpcflow.ParameterError as e:
        msg = str(e).splitlines()
        res.check("design_channel(300) refuses", "ParameterError: " + msg[0][:80] + " … " + msg[-1].strip()[:160],
                  True)
    d = design.design_channel(40, lc_candidates=(1.25,), ma_max=0.4)
    res.check("explicit opt-in ma_max = 0.4", f"lc = 1.25 accepted, Ma = {d.mach:.3f} (mach_ok vs 0.4)",
              d.admissible and d.mach > 0.3)
    e = design.evaluate_parameters(40, radius=25.0, lc=1.25, dt=0.1)
    res.check("evaluate_parameters flags it", f"admissible = {e.admissible}, mach_ok = {e.mach_ok}",
              not e.admissible and not e.mach_ok)
    from mpcflow.colloid import run_constrained

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        r = run_constrained(reynolds=40, a_over_R=0.3, r_over_R=0.3, radius=4.0, length=4.0, lc=1.0,
                            steps=1600, sample_every=100, warmup=0, seed=2)
    msgs = [str(x.message) for x in w if "bounds" in str(x.message)]
    res.check("run at Ma > 0.3 warns (no error)", (msgs[0] if msgs else "no warning")
              + f"; ran, f = {r.lift_force:.3g}", bool(msgs) and np.isfinite(r.lift_force))
    return res


# ----------------------------------------------------------------------------------------------
# cases: colloid near the wall


def case_large_sphere_near_wall(steps=4000):
    R, a = 6.0, 3.0
    gap = 0.3
    res = CaseResult("a0.5-near-wall", "a/R = 0.5 constrained near the wall (gap 0.3 lc)",
                     f"R = {R:g}, L = 12, a = {a:g}, r = R − a − {gap} , Re = 10, {steps} steps")
    fl, d = channel_with_colloid(10, R, 12.0, a, R - a - gap, "constrained", seed=5)
    ledger = Ledger(fl)
    fl.reset_colloid_record()
    ledger = Ledger(fl)
    watch = run_and_watch(fl, steps, 100)
    rec = fl.colloid_record()
    f = rec["radial"] / (rec["steps"] * d.dt)
    res.check("lift (informational)", f"f = {f:.3g} (f / ρν² = {f / (design_params(d).density * d.viscosity**2):.3g})",
              None)
    res.check("lift finite", f"{f:.3g}", np.isfinite(f))
    channel_invariants(res, fl, ledger, watch)
    return res


def case_touching_wall(steps=3000):
    R, a = 6.0, 2.0
    res = CaseResult("touching-wall", "free sphere started touching the wall, moving into it",
                     f"R = {R:g}, L = 8, a = {a:g}, r0 = R − a exactly, v_r0 = +0.2, Re = 10, {steps} steps")
    fl, d = channel_with_colloid(10, R, 8.0, a, R - a, "free", seed=6)
    fl.set_colloid_motion((0.2, 0.0, d.max_velocity * (1 - ((R - a) / R) ** 2)))
    ledger = Ledger(fl)
    watch = run_and_watch(fl, 200, 1, temperature=False)  # every step while it bounces
    watch = run_and_watch(fl, steps - 200, 50, watch)
    rec = fl.colloid_record()
    res.check("wall contact recorded", f"|p_contact| = {np.linalg.norm(rec['wall_contact']):.3g}",
              np.linalg.norm(rec["wall_contact"]) > 0)
    channel_invariants(res, fl, ledger, watch)
    return res


def case_subcell_gap(steps=3000):
    R, a, gap = 5.0, 1.5, 0.4
    res = CaseResult("gap-below-cell", "free sphere with a gap of 0.4 lc to the wall",
                     f"R = {R:g}, L = 8, a = {a:g}, r0 = R − a − {gap}, Re = 5, {steps} steps (every step for 300)")
    fl, d = channel_with_colloid(5, R, 8.0, a, R - a - gap, "free", seed=7)
    ledger = Ledger(fl)
    watch = run_and_watch(fl, 300, 1, temperature=False)
    watch = run_and_watch(fl, steps - 300, 50, watch)
    channel_invariants(res, fl, ledger, watch)
    return res


# ----------------------------------------------------------------------------------------------
# cases: particles per cell and mean free path


def _cell_occupation(fl):
    """Fraction of the cells lying wholly inside the channel (unshifted grid) with 0, 1, 2 particles."""
    lc = fl.params.lc
    x = fl.positions()
    idx = np.floor(x / lc).astype(np.int64)
    nc = int(math.ceil(fl.radius / lc))
    ix, iy, iz = idx[:, 0] + nc, idx[:, 1] + nc, idx[:, 2]
    nz = int(round(fl.length / lc))
    counts = np.zeros((2 * nc, 2 * nc, nz), dtype=np.int64)
    np.add.at(counts, (ix, iy, iz), 1)
    c = (np.arange(2 * nc) - nc) * lc
    far = np.maximum(np.abs(c), np.abs(c + lc))
    inside = (far[:, None] ** 2 + far[None, :] ** 2) <= fl.radius**2
    cc = counts[inside]
    return [(cc == k).mean() for k in range(3)], cc.size


def case_particles_per_cell(n, rule, steps, R=5.0, L=8.0, seed=8):
    res = CaseResult(f"n{n:g}-{rule}", f"n = {n:g} particles per cell, MPC-{rule.upper()}",
                     f"R = {R:g}, L = {L:g}, lc = 1, Δt = 0.1, Re = 2, free sphere a = 1.5, {steps} steps")
    fl, d = channel_with_colloid(2, R, L, 1.5, 1.0, "free", n=n, rule=rule, seed=seed)
    occ, cells = _cell_occupation(fl)
    res.check("cells with 0 / 1 / 2 particles", " / ".join(f"{100 * o:.1f} %" for o in occ) + f" of {cells} inner cells",
              None if n > 5 else sum(occ) > 0.3)
    ledger = Ledger(fl)
    watch = run_and_watch(fl, steps, 100)
    channel_invariants(res, fl, ledger, watch)
    return res


def sphere_temperatures(fl, steps, every):
    """Time averages of M V_k² and I ω_k² per component (equipartition: both = kBT)."""
    c = fl.colloid()
    M, I = c["mass"], c["inertia"]
    tv, tw = [], []
    for _ in range(steps // every):
        fl.step(every)
        c = fl.colloid()
        tv.append(M * float((c["velocity"][:2] ** 2).mean() if c["mode"] == "free" else 0.0))
        tw.append(I * float((c["omega"] ** 2).mean()))
    return np.array(tv), np.array(tw)


def _equipartition_check(res, label, tv, tw, kbt=1.0, tol=0.15):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bv, bw = blocking_analysis(tv), blocking_analysis(tw)
    ok = abs(bv.mean / kbt - 1) < max(tol, 3 * bv.error) and abs(bw.mean / kbt - 1) < max(tol, 3 * bw.error)
    res.check(f"{label}: sphere equipartition", f"M<V_x,y²> = {_pm(bv.mean, bv.error)}, I<ω²> = {_pm(bw.mean, bw.error)} "
              f"(kBT = {kbt:g}, tolerance {100 * tol:.0f} %)", ok)


def case_mean_free_path(steps=3000):
    res = CaseResult("lambda-1", "large mean free path λ = 1 cell (Δt = 1, lc = 1)",
                     f"fluid only: R = 5, L = 8, n = 10, Re = 2, {steps} steps; free sphere a = 1.5 (R = 5) "
                     f"for 100 steps; free sphere a = 3 (R = 6, L = 8) for {steps} steps")
    fl, d = channel_with_colloid(2, 5.0, 8.0, 0.0, 0.0, "free", dt=1.0, seed=9)
    res.check("design numbers", f"λ = {d.mean_free_path:g}, ν = {d.viscosity:.3f}, Sc = {d.schmidt:.2f} "
              f"(admissible = {d.admissible}), Ma = {d.mach:.3f}", None)
    ledger = Ledger(fl)
    watch = run_and_watch(fl, steps, 100)
    channel_invariants(res, fl, ledger, watch)
    fl, d = channel_with_colloid(2, 5.0, 8.0, 1.5, 1.0, "free", dt=1.0, seed=9)
    worst, worst_v, when = 0.0, 0.0, None
    for s in range(100):
        fl.step(1)
        c = fl.colloid()
        r = math.hypot(*c["position"][:2])
        if r > worst:
            worst = r
        worst_v = max(worst_v, float(np.linalg.norm(c["velocity"])))
        if when is None and r > 5.0 - 1.5 + 1e-9:
            when = fl.steps_done
    res.check("sphere a = 1.5 (λ/a = 0.67) stays in the channel",
              f"max r_c = {worst:.4g} (R − a = 3.5), max |V| = {worst_v:.3g}"
              + (f"; left the channel at step {when}, no error" if when else ""), when is None)
    fl, d = channel_with_colloid(2, 6.0, 8.0, 3.0, 0.5, "free", dt=1.0, seed=10)
    ledger = Ledger(fl)
    watch = Watch(fl)
    watch.look()
    tv, tw = sphere_temperatures(fl, steps, 10)
    watch.look()
    _equipartition_check(res, "a = 3 (λ/a = 0.33)", tv, tw)
    sub = CaseResult("", "", "")
    channel_invariants(sub, fl, ledger, watch)
    for c in sub.checks:
        res.check("a = 3: " + c.name, c.figure, c.ok)
    return res


def case_sphere_equipartition(steps=20000):
    res = CaseResult("sphere-equipartition", "free sphere in a periodic box: equipartition vs λ/a",
                     f"box 10³, lc = 1, n = 10, a = 2; Δt = 0.1 and 0.5; {steps} steps each, sampled every 10")
    for dt in (0.1, 0.5):
        fl = Fluid.periodic_box(Params(lc=1.0, n=10, dt=dt), box=(10.0, 10.0, 10.0), seed=31)
        fl.add_colloid(2.0, position=(5.0, 5.0, 5.0), mode="free")
        c = fl.colloid()
        p0 = fl.momentum() + c["mass"] * c["velocity"]
        tv, tw = sphere_temperatures(fl, steps, 10)
        _equipartition_check(res, f"Δt = {dt:g} (λ/a = {dt / 2:g})", tv, tw, tol=0.1)
        c = fl.colloid()
        p1 = fl.momentum() + c["mass"] * c["velocity"]
        res.check(f"Δt = {dt:g}: total momentum", f"|Δp| = {np.linalg.norm(p1 - p0):.2e}",
                  np.linalg.norm(p1 - p0) < 1e-9 * fl.particle_count)
    return res


# ----------------------------------------------------------------------------------------------
# long run


def rss_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def case_long_run(steps=1_000_000, chunk=10_000, progress=None):
    R, L, a = 4.0, 6.0, 1.0
    res = CaseResult("long-run", f"long run, {steps:.0e} steps of a reduced channel",
                     f"R = {R:g}, L = {L:g}, lc = 1, Δt = 0.1, n = 10, Re = 1, free sphere a = {a:g}, "
                     f"checked every {chunk} steps")
    fl, d = channel_with_colloid(1, R, L, a, 1.0, "free", seed=12)
    ledger = Ledger(fl)
    watch = Watch(fl)
    watch.look()
    t0 = time.perf_counter()
    rss, temps, times, worst_bal = [], [], [], 0.0
    tv, tw = [], []
    done = 0
    while done < steps:
        k = min(chunk, steps - done)
        fl.step(k)
        done += k
        watch.look()
        temps.append(watch.temps[-1])
        times.append(done)
        rss.append(rss_mb())
        bal, scale = ledger.residual()
        worst_bal = max(worst_bal, bal / scale)
        c = fl.colloid()
        tv.append(c["mass"] * float((c["velocity"][:2] ** 2).mean()))
        tw.append(c["inertia"] * float((c["omega"] ** 2).mean()))
        if progress:
            progress(done, steps)
    wall = time.perf_counter() - t0
    res.check("steps done", f"{fl.steps_done} in {wall:.0f} s ({fl.steps_done / wall:.0f} steps/s, "
              f"{fl.particle_count} particles)", fl.steps_done == steps)
    t = np.array(temps)
    tt = np.array(times, dtype=float)
    if t.size >= 4:
        coef, cov = np.polyfit(tt / steps, t, 1, cov=True)
        slope, err = coef[0], math.sqrt(cov[0, 0])
        res.check("no temperature drift", f"mean {t.mean():.4f}, change over the run {slope:+.4f} ± {err:.4f}",
                  abs(slope) < max(4 * err, 0.005))
    res.check("worst momentum residual", f"{worst_bal:.1e} of the scale (over all checks)", worst_bal <= 1e-9)
    if len(rss) >= 4:
        first = rss[max(1, len(rss) // 10) - 1]
        growth = max(rss) - first
        res.check("memory flat", f"RSS {first:.1f} MB after {times[max(1, len(rss) // 10) - 1]} steps, "
                  f"max {max(rss):.1f} MB, end {rss[-1]:.1f} MB (growth {growth:+.1f} MB)", growth < 5.0)
    if len(tv) >= 16:
        _equipartition_check(res, "snapshots", np.array(tv), np.array(tw))
    channel_invariants(res, fl, ledger, watch)
    return res


# ----------------------------------------------------------------------------------------------
# Langevin


def _wall_table(k=50.0, r_eq=0.6, amp=0.2, eps=0.01, r_wall=1.0):
    r = np.concatenate([np.linspace(0, 0.9, 19), np.linspace(0.92, r_wall, 5)])
    f = k * r * (1 - r / r_eq) - amp / (r_wall + eps - r) + amp / (r_wall + eps)
    return bz.LiftForceTable(r, f)


def case_langevin_limit():
    from scipy import stats as sst

    res = CaseResult("langevin-limit", "Langevin integrator at its stability limit",
                     "lift k r (1 − r/0.6) with a wall pole 0.01 beyond r_wall = 1; M = 1, kBT = 1, "
                     "ξ = 0.5 and 20; dt = 0.99 dt_max; 4000 trajectories")
    table = _wall_table()
    probe = bz.CrossSectionLangevin(table, mass=1.0, friction=1.0, kBT=1.0, r_wall=1.0, dt=1e-5)
    dt_max = probe.dt_max
    res.check("dt_max", f"{dt_max:.4g} (k_max = {probe.max_stiffness:.4g})", np.isfinite(dt_max) and dt_max > 0)
    try:
        bz.CrossSectionLangevin(table, mass=1.0, friction=1.0, kBT=1.0, r_wall=1.0, dt=1.001 * dt_max)
        res.check("dt = 1.001 dt_max refused", "accepted", False)
    except ValueError as e:
        res.check("dt = 1.001 dt_max refused", "ValueError: " + str(e)[:90] + " …", "beyond the stable range" in str(e))
    for friction in (0.5, 20.0):
        lg = bz.CrossSectionLangevin(table, mass=1.0, friction=friction, kBT=1.0, r_wall=1.0, dt=0.99 * dt_max)
        relax = max(1.0 / friction, friction / 50.0)
        n_steps = int(10 * relax / lg.dt) + 1
        x0 = bz.initial_positions_at_radius(0.3, 4000, rng=1)
        run = lg.run(n_steps, x0, rng=2, save_every=n_steps)
        radii = run.radii()[-1]
        dist = lg.boltzmann()
        p = sst.kstest(radii, dist.cdf).pvalue
        res.check(f"ξ = {friction:g}: stationary P(r) = Boltzmann", f"{n_steps} steps, KS p = {p:.3f}, "
                  f"max r = {radii.max():.4f}, {run.wall_reflections} reflections",
                  p > 1e-3 and radii.max() <= 1.0 and np.isfinite(radii).all())
    return res


def case_langevin_room_temperature():
    from mpcflow import units

    res = CaseResult("langevin-room-T", "Langevin and Boltzmann at room temperature (delta-like P(r))",
                     "paper-like lift (R = 25 MPCD, a/R = 0.3); units R = 25 µm, water; T = 293.15 K")
    R, a = 25.0, 7.5
    r_wall = R - a
    rho, nu = 10.0, 0.42
    scale = rho * nu**2
    r = np.linspace(0.0, r_wall, 41)
    r_eq = 0.6 * R
    f = scale * 40.0 * (r / R) * (1 - r / r_eq) - scale * 2.0 / (r_wall + 0.5 - r) + scale * 2.0 / (r_wall + 0.5)
    table = bz.LiftForceTable(r, f).with_zero_axis_force()
    u = units.PhysicalUnits(rho_mpcd=rho, nu_mpcd=nu, channel_radius_mpcd=R, channel_radius_si=25e-6)
    kbt = u.thermal_energy_mpcd()
    dist = units.room_temperature_distribution(table, u, r_wall)
    res.check("kBT(room) in MPCD units", f"{kbt:.3g}", 0 < kbt < 1e-3)
    M = bz.colloid_mass(rho, a)
    xi = bz.stokes_friction(rho, nu, a)
    probe = bz.CrossSectionLangevin(table, mass=M, friction=xi, kBT=kbt, r_wall=r_wall, dt=1e-3)
    from scipy.optimize import brentq

    r0 = brentq(lambda x: float(probe.lift.force(np.array([x]))[0]), 0.3 * R, r_wall - 0.1)
    k0 = -float(probe.lift.force_derivative(np.array([r0]))[0])
    sd_expect = math.sqrt(kbt / k0)
    res.check("Boltzmann P(r) at room T", f"r_max = {dist.r_max:.5f} (zero of f at {r0:.5f}), FWHM = {dist.fwhm:.3g} "
              f"(FWHM/R = {dist.fwhm / R:.2g}; Gaussian {2.3548 * sd_expect:.3g})",
              abs(dist.r_max - r0) < 0.1 * dist.fwhm + 1e-6 and dist.fwhm / R < 0.01
              and abs(dist.fwhm / (2.3548 * sd_expect) - 1) < 0.1)
    dt = 0.95 * probe.dt_max
    lg = bz.CrossSectionLangevin(table, mass=M, friction=xi, kBT=kbt, r_wall=r_wall, dt=dt)
    relax = max(M / xi, xi / k0)
    n_steps = int(20 * relax / dt) + 1
    x0 = bz.initial_positions_at_radius(0.3 * R, 4000, rng=3)
    run = lg.run(n_steps, x0, rng=4, save_every=n_steps)
    radii = run.radii()[-1]
    res.check("Langevin at room T, dt = 0.95 dt_max", f"dt = {dt:.3g}, {n_steps} steps, 4000 trajectories from r = 0.3 R: "
              f"<r> = {radii.mean():.5f}, sd = {radii.std():.3g} (expect {sd_expect:.3g})",
              abs(radii.mean() - r0) < 5 * sd_expect / math.sqrt(radii.size) + 0.05 * sd_expect
              and 0.9 < radii.std() / sd_expect < 1.1 and np.isfinite(radii).all())
    return res


# ----------------------------------------------------------------------------------------------
# NaN/Inf watch


def _try(fn):
    try:
        return fn(), None
    except Exception as e:  # noqa: BLE001 - recorded
        return None, e


def case_nan_watch():
    """What the engine does today when a non-finite value appears."""
    res = CaseResult("nan-watch", "NaN/Inf watch", "box 4³ and channel R = 3, L = 4; lc = 1, n = 10, Δt = 0.1")
    P = Params(lc=1.0, n=10, dt=0.1)

    def box():
        return Fluid.periodic_box(P, box=(4, 4, 4), seed=1)

    # 1. NaN velocities are refused at the door
    fl = box()
    _, e = _try(lambda: fl.set_velocities(np.full((fl.particle_count, 3), np.nan)))
    res.check("set_velocities(NaN)", _err(e) if e else "accepted",
              isinstance(e, mpcflow.ParameterError) and "non-finite" in str(e))
    # 2. body force that overflows in the first streaming
    for scene in ("box", "channel"):
        mk = (lambda: Fluid.periodic_box(P, box=(4, 4, 4), seed=1, body_force=(1.7e308, 0, 0))) if scene == "box" else \
            (lambda: Fluid.channel(P, radius=3.0, length=4.0, seed=1, body_force=1.7e308))
        f2 = mk()
        _, e = _try(lambda: f2.step(5))
        res.check(f"{scene}: g = 1.7e308", _err(e) if e else "ran",
                  isinstance(e, mpcflow.NumericalError) and "step" in str(e) and "particle" in str(e))
    # 3. Δt = 1e300 overflows the streaming
    f3 = Fluid.channel(Params(lc=1.0, n=10, dt=1e300), radius=3.0, length=4.0, seed=1, body_force=1e-3)
    _, e = _try(lambda: f3.step(1))
    res.check("channel: Δt = 1e300", _err(e) if e else "ran", isinstance(e, mpcflow.NumericalError))
    # 4. tiny lc: the count overflows and is refused
    _, e = _try(lambda: Fluid.periodic_box(Params(lc=1e-300, n=3, dt=0.1), box=(4e-300,) * 3, seed=1))
    res.check("lc = 1e-300", _err(e) if e else "ran", isinstance(e, mpcflow.ParameterError))
    _, e = _try(lambda: (lambda f: (f.step(3), f.temperature()))(
        Fluid.channel(Params(lc=1e-100, n=3, dt=0.1), radius=3e-100, length=4e-100, seed=1)))
    res.check("lc = 1e-100 (scale-free)", "ran, finite" if e is None else _err(e), e is None)
    # 5. huge but finite velocities: a collision overflows to NaN; the step returns without error
    f5 = box()
    f5.set_velocities(np.full((f5.particle_count, 3), 1e308))
    _, e = _try(lambda: f5.step(1))
    v = f5.velocities()
    bad = int((~np.isfinite(v)).any(axis=1).sum())
    res.check("all v = 1e308: step 0", (f"returned without error; {bad} of {f5.particle_count} particles have "
              f"non-finite velocity, momentum = {f5.momentum()[0]}") if e is None else _err(e),
              e is not None or bad == 0)
    ck = f5.checkpoint()
    _, e2 = _try(lambda: f5.step(1))
    res.check("all v = 1e308: step 1", _err(e2) if e2 else "ran", isinstance(e2, mpcflow.NumericalError))
    res.check("state after the error", f"steps_done = {f5.steps_done}; positions finite = "
              f"{bool(np.isfinite(f5.positions()).all())}; checkpoint taken before still loads: "
              f"{Fluid.from_checkpoint(ck).steps_done == 1}", None)
    # 6. observables with a large drift: the kinetic temperature loses precision
    f6 = box()
    t0 = f6.temperature()
    f6.set_velocities(f6.velocities() + 1e9)
    t1 = f6.temperature()
    res.check("temperature() after adding a uniform drift 1e9", f"{t1:.4g} (without the drift {t0:.4f})",
              abs(t1 / t0 - 1) < 1e-3)
    f7 = Fluid.periodic_box(P, box=(4, 4, 4), seed=1, body_force=(1e10, 0, 0))
    f7.step(5)
    t7 = f7.temperature()
    res.check("temperature() under g = 1e10 (5 steps)", f"{t7:.4g}", t7 > 0)
    # 7. a fast free sphere in the channel
    f8 = Fluid.channel(P, radius=4.0, length=6.0, seed=1)
    f8.add_colloid(1.0, position=(0.0, 0.0, 3.0), mode="free")
    f8.set_colloid_motion((30.0, 0.0, 0.0))
    worst = 0.0
    _, e = _try(lambda: [f8.step(1) for _ in range(30)])
    for _ in range(1):
        worst = max(worst, math.hypot(*f8.colloid()["position"][:2]))
    res.check("free sphere |V| Δt = 3 lc (Ma ≈ 23), R = 4, a = 1", (f"no error; after 30 steps r_c = {worst:.3g} "
              f"(R − a = 3), |V| = {np.linalg.norm(f8.colloid()['velocity']):.3g}") if e is None else _err(e),
              e is not None or worst <= 3.0 + 1e-9)
    res.finding = ("" if res.passed else "engine: see 'Engine findings' below")
    return res


# ----------------------------------------------------------------------------------------------
# the matrix


def all_cases(long_steps=1_000_000, progress=None):
    """(key, zero-argument function) for every case, in report order."""
    return [
        ("re0.1-constrained", lambda: case_low_re_constrained(0.1)),
        ("re1-constrained", lambda: case_low_re_constrained(1.0)),
        ("re0.1-free", lambda: case_low_re_free(0.1)),
        ("re1-free", lambda: case_low_re_free(1.0)),
        ("re3-boltzmann", case_boltzmann_free_vs_constrained),
        ("re40-lc1", case_re40),
        ("ma-above-0.3", case_mach_above_bound),
        ("a0.5-near-wall", case_large_sphere_near_wall),
        ("touching-wall", case_touching_wall),
        ("gap-below-cell", case_subcell_gap),
        ("n3-at+a", lambda: case_particles_per_cell(3, "at+a", 3000)),
        ("n3-at-a", lambda: case_particles_per_cell(3, "at-a", 3000)),
        ("n50-at+a", lambda: case_particles_per_cell(50, "at+a", 1500, R=4.0, L=6.0)),
        ("lambda-1", case_mean_free_path),
        ("sphere-equipartition", case_sphere_equipartition),
        ("long-run", lambda: case_long_run(long_steps, progress=progress)),
        ("langevin-limit", case_langevin_limit),
        ("langevin-room-T", case_langevin_room_temperature),
        ("nan-watch", case_nan_watch),
    ]


def run_case(key, fn):
    t0 = time.perf_counter()
    try:
        res = fn()
    except Exception as e:  # noqa: BLE001 - an unexpected error is a failed case, recorded
        res = CaseResult(key, key, "")
        res.error = _err(e) + "\n" + traceback.format_exc(limit=3)
    res.seconds = time.perf_counter() - t0
    return res


ENGINE_FINDINGS = """\
## Engine findings and their fixes

Every finding below was fixed in the engine and is pinned by a regression test named after it.

1. A collision that overflowed left NaN velocities without an error. Now the step raises
   `NumericalError` naming step, particle and cell (8e86b66; tests/test_fuzz.py).
2. `temperature()` lost all precision under a large common drift (one-pass Σv² − N v̄²; 547 instead
   of 0.967 after adding 1e9 to every velocity, negative under g = 1e10). Now two passes (mean,
   then deviations): case `nan-watch`.
3. A fast free sphere (|V| Δt ≳ 2.5 lc) left the channel. Now the centre is reflected at r⊥ = R − a
   as an event of the streaming, and a sphere that would cross its whole room in one step is an
   error (tests/test_colloid.py::test_colloid_crossing_the_channel_in_one_step_is_an_error).
4. A free sphere ran hot: ⟨M V²/2⟩ +4.5 %, ⟨I ω²/2⟩ +7.7 % at a = 2, Δt = 0.1, and M⟨V²⟩ = 1.3 kBT
   at λ/a = 0.33. Cause: the ghosts of all overlapped cells pull on the sphere at once with its
   velocity before the collision, an explicit (Euler) friction step with A = Σ μ_c/M ≈ 0.45, whose
   stationary energy is (3/2) kBT/(1 − A/2). Now the ghosts move with the sphere's midpoint motion
   (Crank–Nicolson; `colloid_collide`), exact for the linear collision rule: cases
   `sphere-equipartition`, `lambda-1`, and the validation tests/test_colloid_validate.py.
5. A constrained sphere drifted against z at rest (−0.005 ± 0.0015 over four seeds) and lagged the
   flow at Re = 1 (v_z = 0.72 u(r)); a free one piled up at the wall. Cause: the particles near the
   sphere were bounced one after the other in storage order (sorted by z), each seeing the
   sphere's velocity after the earlier ones. Now the events run in time order (`colloid_stream`):
   cases `re1-constrained`, `re1-free`; colloid_stream::tests::the_outcome_does_not_depend_on_the_
   storage_order.
6. An external force on a free sphere let fluid into it (the reach of the near test lacked the
   accelerations; c728e24, tests/test_fuzz.py).
7. Particles that bounce off the wall into the sphere–wall gap, and particles that pass half a
   short period within a long step, were not streamed with the sphere and could end inside it
   (−0.008 a at a sphere touching the wall, −1.1 at λ = lc in a period of 8). Now the near set
   takes a wall-reflected particle's full reach and every image it can meet: cases
   `touching-wall`, `gap-below-cell`, `lambda-1`; tests/test_colloid.py::test_fluid_reflected_by_
   the_wall_never_ends_inside_the_sphere and ::test_fluid_meets_the_periodic_image_it_moves_towards.
8. No memory bound on the particle count: a request between the machine's memory and 2³² − 2
   particles aborted the process. Now the estimate (108 B per particle + 16 B per cell) is reserved
   once and compared with MemAvailable; too large a count is a `ParameterError` that says how much
   memory it needs (tests/test_fuzz.py::test_oversized_fluid_raises_instead_of_aborting).

## A finding that was the case's, not the engine's

Four pooled runs of `re1-free` (all started at r = 0.5 r_acc) showed the free sphere
at Re = 1 depleted next to the wall (outer equal-area bin 0.141, 4.1 σ by blocking errors). Runs of 120 000 steps, R = 4, a = 1.2, errors from the spread of independent runs, gave:

- at rest (Re = 0), 20 runs: bins 0.207, 0.207, 0.200, 0.195, 0.191 (± 0.004–0.011, max |z| 1.1);
  the held sphere at gaps of 0.15 and 0.05 lc: f = 0.016 ± 0.095 and 0.064 ± 0.113 (10⁶ steps each):
  no spurious force of the coupling next to the wall;
- Re = 1 from r = 0.5 r_acc, 12 runs: first halves 0.204, **0.238**, 0.211, 0.189, **0.158**,
  second halves 0.202, 0.210, 0.203, 0.198, 0.187: the runs over-sample their start bin for
  thousands of steps (the sphere crosses its room about once per 7000);
- Re = 1 from stratified start radii (one run per equal-area stratum), 16 runs: 0.209, 0.192,
  0.193, 0.202, 0.204 (± 0.005–0.014, max |z| 1.5): uniform;
- Re = 3: the held sphere's lift 0.11 ± 0.12 (r = 0.75), −0.05 ± 0.17 (1.5), 0.11 ± 0.15 (2.0),
  −0.26 ± 0.18 (2.4), **−0.96 ± 0.24** (2.7, gap 0.1 lc: the wall's inertial lift, of order
  ρ γ_w² a⁴ ≈ 0.13 times a contact coefficient of a few); its Boltzmann distribution 0.204, 0.207,
  0.209, 0.205, 0.176 against the free sphere's (8 runs) 0.218, 0.217, 0.203, 0.194, 0.169, within
  0.9 σ in every bin. At Re = 1 the same lift is nine times weaker: about 1 % in the outer bin.

The free-sphere cases therefore start their runs from stratified radii and take their errors from
the runs' spread, and `re3-boltzmann` checks the paper's Fig. 12 in this small channel.
"""


def write_markdown(results, path=DOC, total_seconds=None, command=None):
    lines = ["# Stability matrix (issue 9)", "",
             "Generated by `python3 benches/stability_report.py`"
             + (f" (`{command}`)" if command else "") + f" on {platform.node() or 'this machine'}, "
             f"{os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M')}; mpcflow {mpcflow.__version__}.",
             "Each case lists its invariant checks with the figures measured; *info* rows are reported, "
             "not judged. The same case functions run under `pytest -m stability` "
             "(tests/test_stability.py).", ""]
    n_pass = sum(r.passed for r in results)
    lines.append(f"**{n_pass} of {len(results)} cases pass**"
                 + (f"; total {total_seconds / 60:.1f} min." if total_seconds else "."))
    lines.append("")
    lines.append("| case | setup | check | figure | result |")
    lines.append("|---|---|---|---|---|")

    def esc(s):
        return str(s).replace("|", "\\|").replace("\n", " ")

    for r in results:
        head = f"**{esc(r.title)}** (`{r.key}`, {r.seconds:.0f} s): **{r.outcome}**"
        if not r.checks:
            lines.append(f"| {head} | {esc(r.setup)} | — | {esc(r.error.splitlines()[0] if r.error else '')} | "
                         f"{'FAIL' if not r.passed else 'pass'} |")
            continue
        for i, c in enumerate(r.checks):
            res = "info" if c.ok is None else ("pass" if c.ok else "**FAIL**")
            lines.append(f"| {head if i == 0 else ''} | {esc(r.setup) if i == 0 else ''} | {esc(c.name)} | "
                         f"{esc(c.figure)} | {res} |")
        if r.error and not r.expected_error:
            lines.append(f"| | | unexpected error | {esc(r.error.splitlines()[0])} | **FAIL** |")
    lines += ["", ENGINE_FINDINGS]
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--long-steps", type=int, default=1_000_000)
    ap.add_argument("--only", default="", help="comma-separated key prefixes")
    ap.add_argument("--out", default=DOC)
    args = ap.parse_args(argv)
    prefixes = [p for p in args.only.split(",") if p]
    t0 = time.perf_counter()
    results = []

    def progress(done, total):
        if done % 100_000 == 0:
            print(f"    long run: {done}/{total} steps, {time.perf_counter() - t0:.0f} s", flush=True)

    for key, fn in all_cases(args.long_steps, progress):
        if prefixes and not any(key.startswith(p) for p in prefixes):
            continue
        print(f"[{key}] …", flush=True)
        r = run_case(key, fn)
        results.append(r)
        print(f"[{key}] {r.outcome} in {r.seconds:.1f} s", flush=True)
        for c in r.checks:
            print(f"    {'info' if c.ok is None else ('ok  ' if c.ok else 'FAIL')} {c.name}: {c.figure}")
        if r.error:
            print("    error:", r.error)
    total = time.perf_counter() - t0
    cmd = "python3 benches/stability_report.py" + (" " + " ".join(argv if argv is not None else sys.argv[1:])
                                                    if (argv if argv is not None else sys.argv[1:]) else "")
    write_markdown(results, args.out, total, cmd)
    print(f"wrote {args.out}; {sum(r.passed for r in results)}/{len(results)} pass; {total:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
