"""Figs. 6, 7 and 12: the Boltzmann P(r) of each lift curve, its r_max and width b, the free runs
beside it, the annulus verdicts and the width exponents."""

from __future__ import annotations

import math
import warnings
from typing import Any, Dict, List, Tuple

import numpy as np

from .. import boltzmann as bz
from .. import kde
from ..plotting import legend_below
from ..stats import block_length, fit_power_law, in_inverse_sqrt_regime, mean_autocorrelation_time
from .convergence import error_against_time
from .document import Document
from .paper import PAPER, PAPER_FLUID
from .results import Curve, force_text, size_text
from .text import Z_RESOLVED, fmt_g, pm, resolved, sigmas, telling_agreement


SAMPLING_SEED = 20120080


BOLTZMANN_SAMPLES = 400


class DistributionSection(Document):
    """Figs. 6, 7 and 12: the Boltzmann route, the free runs, the annulus, size-trend and width verdicts."""

    def fig12(self):
        self.w("## Figs. 6, 7 and 12: P(r) of the Boltzmann route and of the free sphere; r_max and b")
        self.w()
        usable, open_well = [], []
        boltzmann: Dict[Tuple, Any] = {}   # the Boltzmann distribution of each usable curve
        on_axis: Dict[str, float] = {}      # the fraction of its draws whose P(r) peaks on the axis
        for c in self.curves:
            f, e, _ = c.lift()
            # two radii off the axis at least (the axis itself, f(0) = 0, is fixed by symmetry)
            if np.sum(c.r > 0) < 2 or not np.all(np.isfinite(e)):
                continue
            # the well's outer side must be measured: a resolved inward lift at the last radius, not
            # only the linear extrapolation beyond it
            if not (f[-1] < 0 and resolved(f[-1], e[-1])):
                open_well.append(c)
                continue
            usable.append(c)
        if open_well:
            self.w("Not on the Boltzmann route yet (no resolved inward lift at its last radius, so the outer "
                   "side of its well would be extrapolated): " + "; ".join(c.name() for c in open_well) + ".")
            self.w()
        if not usable:
            self.w("No lift curve with two radii off the axis or more (f(0) = 0 by symmetry) and a measured inward "
                   "lift yet: **cannot tell**.")
            self.w()
            return
        plt = self.plt()
        # (a) the Boltzmann route of every usable curve; (b) each free point beside the Boltzmann P(r)
        # of its own lift curve, the uniform P of no focusing and the annulus test's axis region
        fig, (ax, ax_free) = plt.subplots(1, 2, figsize=(12, 4.6), sharey=True)
        rows = []
        colours: Dict[Tuple, str] = {}
        for c in usable:
            R, a = c.key.R, c.key.a * c.key.R
            # f(0) = 0 by symmetry, whether or not the axis was run; one fluid, one unit ρν²
            r_tab, f_tab, e_tab = c.with_axis()
            unit = c.points[0].force_unit
            table = bz.LiftForceTable(r_tab * R, f_tab * unit, e_tab * unit)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                unc = bz.boltzmann_uncertainty(table, 1.0, bz.accessible_radius(R, a), method="linear",
                                               n_samples=BOLTZMANN_SAMPLES, rng=SAMPLING_SEED)
            boltzmann[c.key.curve()] = unc
            rr = unc.r_eval
            W = unc.pdf * R**2
            line, = ax.plot(rr / R, W, "-" if c.key.mg else "--", lw=1.2, label=f"Boltzmann, {c.name()}")
            colours[c.key.setting()] = line.get_color()   # the free runs of the same point share it
            ax.fill_between(rr / R, np.maximum(unc.pdf - unc.pdf_error, 0) * R**2, (unc.pdf + unc.pdf_error) * R**2,
                            color=line.get_color(), alpha=0.2, lw=0)
            # the radii the lift was measured at: the curve between them is the linear interpolation
            # (one row of ticks per curve, so that none hides another's)
            ax.plot(c.r, np.full(c.r.shape, 0.03 + 0.045 * len(rows)), "|", ms=9, mew=1.5, color=line.get_color(),
                    transform=ax.get_xaxis_transform(), clip_on=False)
            law = self.paper_width(c)
            law_txt = "—"
            if math.isfinite(unc.fwhm) and unc.fwhm_error > 0:
                z = (unc.fwhm / R - law) / (unc.fwhm_error / R)
                rel = unc.fwhm_error / unc.fwhm
                law_txt = f"{law:.3f} ({sigmas(z)}: " + (
                    "disagrees" if resolved(z) else "agrees" if rel < 0.25 else
                    f"consistent, but b is known only to ± {100 * rel:.0f} %") + ")"
            on_axis[c.name()] = float(np.mean(unc.r_max_samples < 0.5 * (rr[1] - rr[0]) + 1e-12))
            rows.append([c.label(), c.key.size(), pm(unc.r_max / R, unc.r_max_error / R),
                         pm(unc.fwhm / R, unc.fwhm_error / R) if math.isfinite(unc.fwhm) else "—",
                         law_txt, f"{c.cpu_hours:.2f}"])
            self.cost_rows.append((f"Fig. 12 Boltzmann {c.name()}", c.cpu_hours))
        # the free runs next to them
        comp_rows, annuli = [], []
        for p in self.free:
            R, a = p.key.R, p.key.a * p.key.R
            # as the run's own r_max and b are (sweep._free_derived)
            runs = [kde.analysed_radii(p.series(i)["r"], R - a) for i in range(p.n)]
            r = np.concatenate(runs)
            P = kde.radial_kde(r, r_outer=R - a)
            tau = mean_autocorrelation_time(runs)
            block = block_length(tau, r.size)
            lo, hi, _ = kde.radial_kde_band(runs, R - a, P.bandwidth, block, P.r, seed=SAMPLING_SEED)
            colour = colours.get(p.key.setting())
            point = f"Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}, {p.key.size()}"
            line, = ax_free.plot(P.r / R, P.P * R**2, ":", lw=1.8, color=colour,
                                 label=f"free runs, {point} ({p.n} run{'s' if p.n != 1 else ''}, "
                                       f"{r.size // block} blocks of 2 τ_int)")
            ax_free.fill_between(P.r / R, lo * R**2, hi * R**2, color=line.get_color(), alpha=0.12, lw=0,
                                 hatch="..")
            rm, b = p.est("r_max", 1.0 / R), p.est("b", 1.0 / R)
            # the paper's r_max and b: of the P(r) of all samples; their errors from the same block
            # bootstrap as the band (two runs' spread is itself uncertain by ~70 %)
            pooled = kde.peak_features(P.r, P.P)
            reps = np.array([[q.r_max, q.b] for q in (kde.peak_features(Q.r, Q.P) for Q in kde.radial_kde_replicates(
                runs, R - a, P.bandwidth, block, seed=SAMPLING_SEED))])
            reps = reps[np.all(np.isfinite(reps), axis=1)]
            pooled_err = np.std(reps, axis=0, ddof=1) if reps.shape[0] >= 8 else np.full(2, math.nan)
            # an annulus (Figs. 5-7 show one for every size and Re): the axis region emptier than no
            # focusing leaves it, tested against no-focusing model runs as correlated as the free runs;
            # and that region against the Boltzmann route of the same point
            k = int(np.argmax(P.P))
            match = [c for c in usable if c.key.setting() == p.key.setting()]
            if match:
                unc = boltzmann[match[0].key.curve()]
                ax_free.plot(unc.r_eval / R, unc.pdf * R**2, "-" if p.key.mg else "--", lw=1.2, color=colour,
                             label=f"Boltzmann, {point}")
                ax_free.fill_between(unc.r_eval / R, np.maximum(unc.pdf - unc.pdf_error, 0) * R**2,
                                     (unc.pdf + unc.pdf_error) * R**2, color=colour, alpha=0.2, lw=0)
            test = bz.annulus_test(r, R - a, tau, run_lengths=[x.size for x in runs], rng=SAMPLING_SEED,
                                   reference=boltzmann[match[0].key.curve()].distribution if match else None)
            # the first radius off the axis that lift curve has: the Boltzmann P(r) there is the linear
            # interpolation of the lift between r = 0 and it
            first = float(match[0].r[match[0].r > 0].min()) if match else math.nan
            annuli.append((p, P.r[k] / R, test, first))
            dist = "no lift curve of the same point"
            diff = "—"
            if match:
                # the noise level from model runs: Langevin runs in the Boltzmann potential as many, as
                # long and as correlated (mean τ_int) as the free runs, the lift errors propagated
                cmp = bz.compare_with_samples(unc.distribution, r, block_size=block,
                                              rng=SAMPLING_SEED, tau_int=tau,
                                              run_lengths=[x.size for x in runs], propagate_force_errors=True,
                                              n_bootstrap=100)
                verdict = cmp.verdict()
                said = {"agree": "not rejected", "disagree": "rejected", "cannot tell": "cannot tell"}[verdict]
                dist = (f"L1 = {cmp.l1:.3f} (± {cmp.l1_error:.3f}, its block-bootstrap spread); noise alone "
                        f"stays below {cmp.threshold():.3f} in 95 % of model runs (τ_int {cmp.tau_model:.0f} "
                        f"samples, the free runs' {tau:.0f}); p = {cmp.p_value():.2f} (the share of "
                        f"noise-alone distances at least as large); no focusing would give "
                        f"{np.mean(cmp.flat_l1):.2f} ± {np.std(cmp.flat_l1, ddof=1):.2f} (power "
                        f"{100 * cmp.power():.0f} %): **{said}**"
                        + ("; longer free runs would tell" if verdict == "cannot tell" else ""))
                # the whole-P(r) distance and the axis region, where equal-width bins in r hold little
                axis_p = test.reference_p_value
                axis_ok = axis_p > 0.05
                overall = ("cannot tell" if verdict == "cannot tell" else
                           "agree" if verdict == "agree" and axis_ok else
                           "disagree" + ("" if verdict == "disagree" else " near the axis"))
                # an axis region that would rarely show the Boltzmann route's depletion, were it right,
                # cannot tell it from no focusing: its "consistent" carries little
                axis_power = test.reference_power()
                if overall == "agree" and axis_power < 0.8:
                    overall = (f"not rejected on the whole P(r) (power {100 * cmp.power():.0f} % against no "
                               f"focusing); near the axis cannot tell (these runs would show the Boltzmann "
                               f"route's depletion as an annulus in {100 * axis_power:.1f} % of "
                               f"{test.reference_fractions.size} model runs)")
                # the noise level of both tests rests on τ_int of r; an error of ⟨r⟩ that has not settled
                # into t^−½ says the runs are shorter than their slowest correlation, and τ_int may be low
                conv = error_against_time(p, "r", 1.0 / R)
                if conv is not None and math.isfinite(conv[3]) and not in_inverse_sqrt_regime(conv[3], conv[4]):
                    overall += (f"; caution: the error of ⟨r⟩ falls as t^{conv[3]:.2f} ± {conv[4]:.2f}, not t^−½, "
                                "so τ_int, and the noise level behind both tests, may be low")
                self.summarize("12", f"free P(r) against Boltzmann, Re = {p.key.re:g}, a/R = {p.key.a:g}, "
                               f"{p.key.force()}, {p.key.size()} ({p.n} run{'s' if p.n != 1 else ''})",
                               "they agree", f"L1 = {cmp.l1:.3f} (noise alone < {cmp.threshold():.3f} in 95 %); "
                               f"axis region {test.fraction / test.reference_fraction:.2f} of Boltzmann's "
                               f"(p = {axis_p:.2f})", overall)
                # r_max and b side by side: the pooled P(r)'s with their block-bootstrap σ, the
                # Boltzmann one's from the sampled lift errors
                parts = []
                for name, value, err, bz_val, bz_err in (
                        ("r_max", pooled.r_max / R, pooled_err[0] / R, unc.r_max / R, unc.r_max_error / R),
                        ("b", pooled.b / R, pooled_err[1] / R, unc.fwhm / R, unc.fwhm_error / R)):
                    if math.isfinite(value) and math.isfinite(err) and math.isfinite(bz_val):
                        d, de = value - bz_val, math.hypot(err, bz_err)
                        parts.append(f"{name}/R {pm(d, de)} ({sigmas(d / de)})" if de > 0 else f"{name}/R {d:+.3f}")
                diff = "; ".join(parts) or "— (too few blocks for a bootstrap σ)"

            def peak_cell(value, err, own):
                return (f"{pm(value / R, err / R) if math.isfinite(err) else f'{value / R:.3f}'} (each run's own: "
                        f"{own.mean:.3f}" + (f", σ eq. 11 {fmt_g(own.spread, 2)}" if own.n >= 2 else "") + ")")

            comp_rows.append([f"Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}", p.key.size(), p.n,
                              peak_cell(pooled.r_max, pooled_err[0], rm), peak_cell(pooled.b, pooled_err[1], b),
                              diff, dist, f"{p.cpu_hours:.2f}"])
            self.cost_rows.append((f"Fig. 12 free Re = {p.key.re:g} a/R = {p.key.a:g} {p.key.force()}", p.cpu_hours))
        # what no focusing gives (uniform over the accessible disc) and the axis region of the annulus test
        for a_R in sorted({p.key.a for p in self.free}):
            ax_free.axhline(1 / (math.pi * (1 - a_R) ** 2), color="grey", lw=0.6, ls="-.",
                            label=f"no focusing (uniform), a/R = {a_R:g}")
            ax_free.axvline((1 - a_R) / 4, color="grey", lw=0.6, ls=(0, (1, 3)),
                            label=f"annulus test: the axis region r < (R − a)/4, a/R = {a_R:g}")
        ax.set_ylabel("P(r) R²  (per unit cross-section area)")
        ax.set_title("(a) Boltzmann P(r) of each lift curve (band: pointwise ± σ from σ_mean of the lift,\n"
                     "cut at 0; ticks: the radii the lift was measured at, f(0) = 0 by symmetry)", fontsize=9)
        ax_free.set_title("(b) free runs (dotted: KDE of all samples, band: block bootstrap) beside the\n"
                          "Boltzmann P(r) of the same point", fontsize=9)
        if not self.free:
            ax_free.text(0.5, 0.5, "no free runs yet", transform=ax_free.transAxes, ha="center")
        # nothing lies beyond the largest accessible radius, 1 − a/R of the smallest sphere
        x_max = min(1.0, max([1 - c.key.a for c in usable] + [1 - p.key.a for p in self.free]) + 0.05)
        n = max(len(x.get_legend_handles_labels()[1]) for x in (ax, ax_free))
        fig.set_size_inches(12, 4.6 + 0.17 * n + 0.2)
        for x in (ax, ax_free):
            x.set_xlabel("r / R")
            x.set_xlim(0, x_max)
            legend_below(x, grow=False)
        fig.suptitle("P(r), ∫ P 2πr dr = 1, P = 0 beyond R − a", fontsize=10)
        fig.tight_layout()
        self.save(fig, "fig12_boltzmann", "Boltzmann P(r) and free runs")
        self.table(["lift curve", "size", "r_max/R (Boltzmann; σ: sampled lift errors)",
                    "b/R (Boltzmann FWHM; σ: sampled lift errors)",
                    "paper's b/R carried to this size", "CPU h"], rows)
        self.w("The last column: \"agrees\" where b is within 2 σ of the law and known to better than 25 %; "
               "\"consistent, but …\" where it is within 2 σ only because its error is larger; \"disagrees\" "
               "from 2 σ.")
        self.w()
        self.w("r_max of the Boltzmann P(r) is r_eq of Fig. 9 where the well is off the axis. Its σ can be "
               "larger: a draw whose outward lift near the axis comes out negative makes the axis the lowest "
               "point of U(r), and its P(r) peaks there although its lift still crosses zero further out "
               "(σ of r_eq counts that crossing). Draws peaking on the axis: "
               + "; ".join(f"{100 * x:.1f} % ({name})" for name, x in on_axis.items())
               + ". Beyond the last measured radius the lift is extrapolated linearly to R − a.")
        self.w()
        self.w("The paper's width law, b/R = 0.314 (a/R)^−1.75 Re^−0.92 at its size, is carried to another "
               "size by the thermal width of a well whose depth scales as ρν²R: b/R ∝ (kBT/(ρν²R))^½ "
               f"(SPEC §8), with the paper's ρ = n/lc³ = {PAPER_FLUID['n']:g}/{PAPER_FLUID['lc']:g}³, "
               f"R = {PAPER_FLUID['R']:g} and ν = {self.paper_nu():.4g} ("
               + ("measured at its resolution by the anchors" if self.paper_nu_measured() else
                  "Table 1's formula value; no anchor has measured it") + ")."
               + (" Like with like: the paper set its flow with the formula ν, so its flow at a nominal Re "
                  "really had Re × (ν_formula/ν)²; a curve here at Re is therefore set beside the law at the "
                  f"nominal Re / {(self.paper_nu(formula=True) / self.paper_nu()) ** 2:.3f}."
                  if self.paper_nu_measured() else ""))
        self.w()
        if comp_rows:
            self.table(["free point", "size", "runs", "r_max/R (KDE of all samples; σ: block bootstrap)",
                        "b/R (KDE of all samples; σ: block bootstrap)",
                        "free − Boltzmann (σ: the block bootstrap and the Boltzmann route's sampled lift errors)",
                        "L1 distance of P(r) to Boltzmann", "CPU h"], comp_rows)
            self.w("The distance test (`mpcflow.boltzmann.compare_with_samples`): L1 = Σ |p − q| of "
                   "the 40-bin histograms of the free runs and of the Boltzmann P(r). Its noise level comes "
                   "from model runs: 200 sets of Langevin runs (eq. 13, overdamped) in the Boltzmann "
                   "potential, as many and as long as the free runs, their friction calibrated so that "
                   "their τ_int of r is the free runs' mean, each set's distance taken to a Boltzmann P(r) "
                   "redrawn within the lift errors and carried to the free runs' τ_int by √(τ_int / the "
                   "set's own estimate), so that the noise of τ_int itself, estimated from few runs, is "
                   "allowed for. L1 lies in [0, 2] (L1/2 is the share of probability that would have to move). "
                   "The distance is not rejected when L1 stays below the 95 % point of those distances; the "
                   "test counts only if it would tell no focusing at all (as many runs, as correlated, without "
                   "lift: uniform over the cross-section) in at least 80 % of draws (its power), else it cannot "
                   "tell. Equal bins in r give the axis region little weight, so the summary's verdict also "
                   "asks whether the fraction of samples near the axis matches the Boltzmann route (the "
                   "annulus bullets below): they agree only if both do. A multinomial of n/(2 τ_int) independent draws would overstate the "
                   "noise: a correlated run sweeps through several bins within one τ_int.")
            self.w()
        else:
            self.w("No free runs yet: the Boltzmann-versus-free comparison (paper Fig. 12) **cannot tell**.")
            self.summarize("12", "free P(r) against Boltzmann", "they agree", "—", "cannot tell (no free runs)")
            self.w()
        self.w("Paper: the Boltzmann P(r) of the interpolated lift force reproduces the simulated P(r) "
               "(Fig. 12); b/R = 0.314 (a/R)^−1.75 Re^−0.92 at R = 25 (the printed 7.84 read as b in "
               "the paper's length unit, R = 25, see the conventions above).")
        self.w()
        self.annulus_verdict(annuli)
        self.size_trends(usable, boltzmann)
        self.width_exponents(usable, boltzmann)

    def paper_nu_measured(self) -> bool:
        return any(p.key.R == PAPER_FLUID["R"] and p.key.lc == PAPER_FLUID["lc"] for p in self.points)

    def paper_nu(self, formula: bool = False) -> float:
        """ν of the paper's fluid: measured where an anchor ran it, else Table 1's formula value
        (`formula`: the kinetic-theory value the anchors' runs give, else Table 1's)."""
        for p in self.points:
            if p.key.R == PAPER_FLUID["R"] and p.key.lc == PAPER_FLUID["lc"]:
                return float(p.rows[0]["nu_formula" if formula else "nu"])
        return PAPER_FLUID["nu_formula"]

    def paper_width(self, c: "Curve") -> float:
        """b/R of the paper's law (R = 25) carried to the size of curve `c` (SPEC §8)."""
        lc, n, R = PAPER_FLUID["lc"], PAPER_FLUID["n"], PAPER_FLUID["R"]
        depth_paper = n / lc**3 * self.paper_nu() ** 2 * R
        row = c.points[0].rows[0]
        depth_here = float(row["density"]) * float(row["nu"]) ** 2 * c.key.R
        # like with like: the paper's nominal Re ran at the realised Re × (ν_formula/ν)²; a curve here at
        # realised Re is set beside the paper's law at nominal Re / (ν_formula/ν)²
        re_paper = c.key.re / (self.paper_nu(formula=True) / self.paper_nu()) ** 2 \
            if self.paper_nu_measured() else c.key.re
        law = PAPER["b_prefactor_read"] * c.key.a ** PAPER["b_exponent_a"] * re_paper ** PAPER["b_exponent_re"]
        return law * math.sqrt(depth_paper / depth_here)

    def size_trends(self, usable: List["Curve"], boltzmann: Dict[Tuple, Any]):
        """Figs. 6 and 7 read off the Boltzmann route: with a larger sphere (one channel, Re and force
        convention) the peak of P(r) moves towards the axis and P(r) narrows; with a larger Re (one
        channel, a/R and convention) the peak moves towards the wall and P(r) narrows (the paper's
        text on Fig. 6). From the smallest to the largest value of the varied parameter."""
        # per varied parameter: (what is held fixed, as text) -> (R, [(value, its Boltzmann route)])
        by_size: Dict[Tuple, Tuple[float, str, List[Tuple[float, Any]]]] = {}
        by_re: Dict[Tuple, Tuple[float, str, List[Tuple[float, Any]]]] = {}
        for c in usable:
            k, unc = c.key, boltzmann[c.key.curve()]
            by_size.setdefault((k.channel(), k.mg), (k.R, f"Re = {k.re:g}, {k.force()}, {k.size()}", []))[2].append(
                (k.a, unc))
            by_re.setdefault((k.R, k.L, k.lc, k.a, k.mg), (k.R, f"a/R = {k.a:g}, {k.force()}, {k.size()}", []))[2].append(
                (k.re, unc))
        for groups, name, figure, title, peak, paper in (
                (by_size, "a/R", "6b, 7", "Size trend (Figs. 6b, 7; Boltzmann route)",
                 (-1, "moves towards the axis"), "r_max towards the axis, b narrower"),
                (by_re, "Re", "6a", "Re trend (Fig. 6a, and r_eq in the text on Fig. 9; Boltzmann route)",
                 (+1, "moves towards the wall"), "r_max towards the wall, b narrower")):
            for _, (R, fixed, items) in sorted(groups.items()):
                said, values, short = _trend(items, R, peak, (-1, "narrows"))
                if not said:
                    continue
                span = f"{name} = {min(x[0] for x in items):g} → {max(x[0] for x in items):g}"
                self.w(f"- **{title}**, {fixed}, {span}: {said}.")
                self.w()
                self.summarize(figure, f"r_max and b against {name} (Boltzmann route), {fixed}, {span}", paper,
                               values, short)

    def annulus_verdict(self, annuli):
        """Item 5 of issue 30: does each force convention give the paper's annulus (Figs. 5-7)?"""
        if not annuli:
            self.summarize("5–7", "annulus of the free sphere", "an annulus", "—", "cannot tell (no free runs)")
            self.w("- **Annulus: cannot tell** — no free runs yet. The paper's Figs. 5–7 show the free sphere "
                   "on an annulus (P(r) peaked off the axis) at the sizes and Re they show (a/R = 0.2–0.5, "
                   "Re = 20 and 40); the campaign's free points tell which force convention gives one.")
            self.w()
            return
        found = {}
        for p, r_pk, test, first in annuli:
            ring = test.resolved()
            runs = f"{p.n} run{'s' if p.n != 1 else ''}"
            found.setdefault(p.key.mg, []).append((ring, p.n, test, p))
            self.summarize("5–7", f"annulus of the free sphere, Re = {p.key.re:g}, a/R = {p.key.a:g}, "
                           f"{p.key.force()}, {p.key.size()} ({runs})", "an annulus",
                           f"axis region at {test.depletion:.2f} of no focusing (p = {test.p_value:.2f})",
                           "an annulus" if ring else "no annulus resolved")
            rho = test.inner_radius / p.key.R
            predicted = test.reference_fraction / test.uniform_fraction
            power = test.reference_power()
            self.w(f"- **Annulus** (free sphere, Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}, "
                   f"{p.key.size()}, {runs}): the KDE of the pooled runs peaks at r/R = {r_pk:.2f} (as in the table). "
                   f"Within r/R < {rho:.3f} (a quarter of the accessible "
                   f"radius R − a, 1/16 of its area) the runs spent {100 * test.fraction:.1f} % of their "
                   f"samples; any P(r) per unit area that does not rise away from the axis puts at least "
                   f"{100 * test.uniform_fraction:.2f} % there (uniform: no focusing), so the depletion, "
                   f"measured / {100 * test.uniform_fraction:.2f} %, is {test.depletion:.2f}. p = "
                   f"{test.p_value:.2f}: the share of no-focusing model runs (as many, as long, τ_int "
                   f"{test.tau_model:.0f} samples" + (", and, the larger p, with the same mobility as the "
                                                       "free sphere" if test.mobility_fractions is not None
                                                       else "") + ") whose fraction came out as small or "
                   "smaller: " + ("**an annulus**, as in the paper's Figs. 5–7" if ring else
                                  "**no annulus resolved** at 95 %" + (
                                      " (P(r) is largest on the axis)" if r_pk == 0 else
                                      "; " + self.annulus_cost(p, test, predicted)))
                   + (f". The Boltzmann route of this point predicts a depletion of {predicted:.2f} (its lift "
                      f"interpolated linearly from the axis to r/R = {first:g}, the first radius run off it); "
                      f"against its model runs the measured fraction has p = {test.reference_p_value:.2f} "
                      "(two-sided): " + (f"consistent; but were the Boltzmann route right, runs like these "
                                         f"would show its depletion as an annulus (p ≤ 0.05 above) in only "
                                         f"{100 * power:.0f} % of cases, so the axis region "
                                         "has little power to tell it from no focusing"
                                         if test.reference_p_value > 0.05 and power < 0.8 else
                                         f"consistent (were it right, these runs would show an annulus in "
                                         f"{100 * power:.0f} % of cases)"
                                         if test.reference_p_value > 0.05 else
                                         "**they differ near the axis**, which the L1 distance of 40 "
                                         "equal bins in r, with little weight there, does not see")
                      if math.isfinite(predicted) else "") + ".")
        said = []
        for mg in sorted(found):
            rings = found[mg]
            n_ring = sum(r for r, *_ in rings)
            where = ("its one free point" if len(rings) == 1 else f"{n_ring} of its {len(rings)} free points"
                     if n_ring else f"none of its {len(rings)} free points")
            said.append(f"{force_text(mg)}: " + (f"an annulus at {where}" if n_ring else f"no annulus resolved at {where}")
                        + " (" + ", ".join(f"p = {t.p_value:.2f}, {n} run{'s' if n != 1 else ''}" for _, n, t, _ in rings)
                        + ")")
        # whether the convention decides it: the axis fractions of the two conventions at one point,
        # against each other, each with the spread of its own no-focusing model runs (as many, as long)
        pairs = [(a, b) for a in found.get(False, []) for b in found.get(True, []) if a[3].key.setting()[:-1]
                 == b[3].key.setting()[:-1]]
        for (_, _, ta, pa), (_, _, tb, pb) in pairs:
            d = tb.fraction - ta.fraction
            de = math.hypot(np.std(ta.null_fractions, ddof=1), np.std(tb.null_fractions, ddof=1))
            said.append(f"the two axis fractions at Re = {pa.key.re:g}, a/R = {pa.key.a:g} (with M g − force-free) "
                        f"differ by {pm(d, de)} ({sigmas(d / de)}; σ from each point's no-focusing model runs): "
                        + ("the convention changes the annulus" if resolved(d, de) else
                           "not resolved, so these runs do not show that the convention decides the annulus"))
        self.w("- **Which convention gives the paper's picture** (an annulus in Figs. 5–7, an off-axis "
               "r_eq in Fig. 9): " + "; ".join(said) + ". The r_eq of each convention is in the force "
               "section above.")
        self.w()

    @staticmethod
    def annulus_cost(p, test, predicted: float) -> str:
        """What would resolve an annulus: runs (and CPU hours) at the measured depletion and at the
        Boltzmann route's prediction."""
        per_run = p.cpu_hours / p.n
        said = []
        for what, d in (("if the measured depletion holds", None), ("at the Boltzmann route's", predicted)):
            if d is not None and not math.isfinite(d):
                continue
            n = test.runs_needed(p.n, d)
            said.append(f"{what}, about {math.ceil(n)} runs ({math.ceil(n) * per_run:.0f} CPU h)"
                        if math.isfinite(n) else f"{what}, none (no depletion)")
        return "what would resolve it at 95 % with 80 % power (normal approximation): " + "; ".join(said)

    def width_exponents(self, usable: List["Curve"], boltzmann: Dict[Tuple, Any]):
        """Fig. 7 from the Boltzmann route: b/R = A (a/R)^α Re^β per force convention and size."""

        groups: Dict[Tuple, List[Tuple[float, float, float, float]]] = {}
        for c in usable:
            unc = boltzmann[c.key.curve()]
            if math.isfinite(unc.fwhm) and math.isfinite(unc.fwhm_error) and unc.fwhm_error > 0:
                groups.setdefault((c.key.R, c.key.lc, c.key.mg), []).append(
                    (c.key.a, c.key.re, unc.fwhm / c.key.R, unc.fwhm_error / c.key.R, c.cpu_hours))
        said = False
        pa, pr = PAPER["b_exponent_a"], PAPER["b_exponent_re"]
        for (R, lc, mg), items in sorted(groups.items()):
            a = np.array([x[0] for x in items])
            re = np.array([x[1] for x in items])
            b = np.array([x[2] for x in items])
            be = np.array([x[3] for x in items])
            hours = sum(x[4] for x in items)
            n_a, n_re = len(set(a)), len(set(re))
            force = force_text(mg)
            if n_a >= 2 and n_re >= 2 and len(items) >= 3:
                fit = fit_power_law(b, a, re, y_err=be, absolute_sigma=True)
                (al, be_), (ale, bee) = fit.exponents, fit.exponents_err * _birge(fit)
                # each agrees only where it also tells the paper's from no dependence at all (0)
                self.summarize("7", f"width exponents of b/R (Boltzmann route), R = {R:g}, {force}", f"{pa:g}, {pr:g}",
                               f"{pm(al, ale)}, {pm(be_, bee)}",
                               f"a/R: {telling_agreement((al - pa) / ale, al / ale, 'no dependence on a/R (0)')}; "
                               f"Re: {telling_agreement((be_ - pr) / bee, be_ / bee, 'no dependence on Re (0)')}")
                # the Re exponent rests on the curves off the most common Re: say how firm their wells are
                common = max(set(re), key=list(re).count)
                weak = [c for c in usable if (c.key.R, c.key.lc, c.key.mg) == (R, lc, mg) and c.key.re != common
                        and not _outward_established(c)]
                self.w(f"- **Width exponents** (Boltzmann route, R = {R:g}, {force}, {len(items)} curves): "
                       f"b/R ∝ (a/R)^{al:.2f} ± {ale:.2f} Re^{be_:.2f} ± {bee:.2f} ({_fit_quality(fit)}); paper "
                       f"{pa:g} and {pr:g}: {(al - pa) / ale:+.1f} σ and {(be_ - pr) / bee:+.1f} σ; {hours:.2f} CPU h."
                       + (" The Re exponent rests on " + ", ".join(f"Re = {c.key.re:g}, a/R = {c.key.a:g}" for c in weak)
                          + ", whose outward branch is not established (within its errors its well may lie on "
                          "the axis)." if weak else ""))
                said = True
            elif n_a >= 2:
                for r0 in sorted(set(re)):
                    m = re == r0
                    if len(set(a[m])) < 2:
                        continue
                    fit = fit_power_law(b[m], a[m], y_err=be[m], absolute_sigma=True)
                    al, ale = fit.exponents[0], fit.exponents_err[0] * _birge(fit)
                    self.summarize("7", f"width exponent of b/R in a/R (Boltzmann route), R = {R:g}, Re = {r0:g}, "
                                   f"{force}", f"{pa:g}",
                                   pm(al, ale), telling_agreement((al - pa) / ale, al / ale,
                                                                  "no dependence on a/R (0)"))
                    self.w(f"- **Width exponent in a/R** (Boltzmann route, R = {R:g}, Re = {r0:g}, {force}, "
                           f"{int(m.sum())} sizes): b/R ∝ (a/R)^{al:.2f} ± {ale:.2f} ({_fit_quality(fit)}); paper "
                           f"{pa:g}: {(al - pa) / ale:+.1f} σ; {sum(items[i][4] for i in np.flatnonzero(m)):.2f} "
                           "CPU h. The Re exponent needs one size "
                           "at two Re.")
                    said = True
        if not said:
            self.summarize("7", "width exponents of b/R in a/R and Re", f"{pa:g}, {pr:g}", "—",
                           "cannot tell (Boltzmann curves at one a/R so far)")
            self.w("- **Width exponents: cannot tell yet** — they need lift curves with a finite Boltzmann width "
                   "at two sphere sizes or more (and two Re for the Re exponent).")
        self.w()


def _trend(items, R: float, peak: Tuple[int, str], width: Tuple[int, str]) -> Tuple[str, str, str]:
    """r_max/R and b/R of the Boltzmann route from the smallest to the largest value of `items`
    ((value, BoltzmannUncertainty)), each against the paper's direction (sign, words): (the text,
    the summary's values, its verdict); empty strings for fewer than two values."""
    if len(items) < 2:
        return "", "", ""
    items = sorted(items, key=lambda x: x[0])
    (_, u0), (_, u1) = items[0], items[-1]
    said, values, short = [], [], []
    for name, v0, e0, v1, e1, (sign, paper) in (
            ("r_max/R", u0.r_max, u0.r_max_error, u1.r_max, u1.r_max_error, peak),
            ("b/R", u0.fwhm, u0.fwhm_error, u1.fwhm, u1.fwhm_error, width)):
        if not all(math.isfinite(x) for x in (v0, e0, v1, e1)):
            said.append(f"{name}: not finite at both")
            continue
        d, de = (v1 - v0) / R, math.hypot(e0, e1) / R
        z = d / de if de > 0 else math.inf * np.sign(d)
        verdict = ("as the paper's" if sign * z >= Z_RESOLVED else
                   "opposite to the paper's" if -sign * z >= Z_RESOLVED else "not resolved")
        said.append(f"{name} {v0 / R:.3f} → {v1 / R:.3f} ({pm(d, de)}, {sigmas(z)}): "
                    + (f"as the paper's, it {paper}" if verdict == "as the paper's" else verdict))
        values.append(f"Δ{name} = {pm(d, de)}")
        short.append(f"{name.split('/')[0]}: {verdict} ({sigmas(z)})")
    return "; ".join(said), "; ".join(values), "; ".join(short)


def _outward_established(c: Curve) -> bool:
    """A resolved outward lift (≥ 2 σ) at a radius off the axis: the well of P(r) lies off the axis."""
    f, e, _ = c.lift()
    return bool(np.any((c.r > 0) & (e > 0) & (f >= Z_RESOLVED * e)))


def _birge(fit) -> float:
    """√(χ²/dof) of a weighted fit where it is above 1 (the points scatter more than their errors
    say), else 1: the factor its exponents' errors are scaled by."""
    return math.sqrt(fit.chi2 / fit.dof) if fit.dof > 0 and fit.chi2 > fit.dof else 1.0


def _fit_quality(fit) -> str:
    if fit.dof <= 0:
        return "through the points: no χ²"
    scaled = ", errors scaled by √(χ²/dof)" if fit.chi2 > fit.dof else ""
    return f"χ² = {fit.chi2:.1f} for {fit.dof} dof, p = {fit.p_value:.2g}{scaled}; σ: the sampled lift errors"
