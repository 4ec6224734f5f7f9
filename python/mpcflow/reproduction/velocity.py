"""Fig. 11: the axial velocity of the held sphere over the measured flow, and the lag exponent."""

from __future__ import annotations

import math
from typing import Dict, List, NamedTuple, Tuple

import numpy as np

from ..stats import fit_power_law
from ..plotting import legend_below
from .document import Document
from .paper import PAPER, PAPER_FLUID
from .results import Est, force_text, same_point_pairs, size_text, velocity_ratio, weighted_mean
from .text import agreement, fmt_g, pm, resolved, sigmas


#: the bounce-back sphere's hydrodynamic radius lies this many cells below a: the Hasimoto drag of a
#: fixed sphere, a = 2 lc, gives a_h = 1.86 lc (docs/validation.md, tests/test_colloid_validate.py);
#: taken as the same fraction of a cell at the larger spheres (SPEC §8)
HYDRODYNAMIC_DEFICIT_LC = 0.14


def hydrodynamic_exponent(exponent: float, a_R, R: float, lc: float) -> float:
    """A power law's exponent in a/R carried to the hydrodynamic radius (a − δ)/R: the same sizes
    span ln(a_max/a_min) in a and ln((a_max − δ)/(a_min − δ)) in a_h, so the exponent against a_h is
    smaller by their ratio (exact for two sizes, the log-mean slope for more)."""
    a = np.asarray(a_R, float) * R
    d = HYDRODYNAMIC_DEFICIT_LC * lc
    return exponent * math.log(a.max() / a.min()) / math.log((a.max() - d) / (a.min() - d))


class Lag(NamedTuple):
    """1 − v̄_z(0)/u_max of a sphere on the axis, over the measured flow of its channel."""

    value: float
    error: float
    cpu_hours: float      # its run's and its channel's Poiseuille run's
    v_axis: Est
    u_max: Est


class VelocitySection(Document):
    """Fig. 11 and the lag exponent."""

    def fig11(self):
        self.w("## Fig. 11: axial velocity v̄_z/u(r) and the lag exponent")
        self.w()
        rows: List[List[str]] = []
        lag: Dict[Tuple, Lag] = {}     # (channel, M g, a/R) -> the lag of its axis point
        ratio_rows: List[List[str]] = []
        ratio_values: Dict[str, List[Tuple[float, float, float, float]]] = {}
        plt = self.plt()
        fig, ax = plt.subplots(figsize=(6, 4))
        drawn = False
        for c in self.curves:
            fl = self.flow_for(c.key)
            if fl is None:
                continue
            ratio, err = [], []
            for p in c.points:
                v = p.est("axial_velocity")
                # the error of u(r) taken as that of u_max, relative (the intercept dominates A − B r²)
                q, qe_v, rel_u = velocity_ratio(self.flows, p, parts=True)
                qe = math.hypot(qe_v, q * rel_u)
                ratio.append(q)
                err.append(qe)
                ratio_rows.append([c.label(), c.key.size(), f"{p.key.r:g}", pm(q, qe), f"{v.n}",
                                   fmt_g(v.chi2 / (v.n - 1) if v.n > 1 else math.nan, 2),
                                   f"{p.cpu_hours + fl.point.cpu_hours:.2f}"])
                ratio_values.setdefault(c.name(), []).append((p.key.r, q, qe, qe_v))
                if p.key.r == 0:
                    lg = Lag(1 - v.mean / fl.u_max.mean,
                             math.hypot(v.error / fl.u_max.mean, v.mean * fl.u_max.error / fl.u_max.mean**2),
                             p.cpu_hours + fl.point.cpu_hours, v, fl.u_max)
                    lag[(c.key.channel(), c.key.mg, c.key.a)] = lg
                    rows.append([c.label(), c.key.size(), v.fmt(), fl.u_max.fmt(), pm(lg.value, lg.error),
                                 f"{lg.cpu_hours:.2f}"])
            colour, style = self.curve_style(c.key)
            # a curve of one point is drawn larger and on top, so that no longer curve hides it
            lone = len(c.r) == 1
            ax.errorbar(c.r, ratio, err, fmt=("D" if lone else "o") + style, ms=7 if lone else 4, lw=1, capsize=2,
                        color=colour, zorder=5 if lone else 2, label=self.curve_label(c.key))
            drawn = True
            self.cost_rows.append((f"Fig. 11 {c.name()}", c.cpu_hours + fl.point.cpu_hours))
        if drawn:
            ax.axhline(1, color="k", lw=0.6)
            ax.set_xlabel("r / R")
            ax.set_ylabel("v̄_z / u(r)   (u: Poiseuille run, ± σ_mean)")
            ax.set_title("Axial velocity of the held sphere over the measured flow (colour: a/R; dashed: "
                         f"force-free, solid: with M g,\ndotted: Re = 10, dash-dot: another size than "
                         f"{self.reference_size()}; bars ± σ_mean, most smaller than the markers)", fontsize=9)
            legend_below(ax)
            fig.tight_layout()
            self.save(fig, "fig11_axial", "Axial velocity over the local flow")
        else:
            plt.close(fig)
            self.w("No held sphere with a Poiseuille run of the same channel and Re yet: **cannot tell**.")
            self.w()
            return
        self.table(["curve", "size", "r/R", "v̄_z/u(r) (σ_mean of both)", "runs", "χ²/(N−1) of the runs",
                    "CPU h (with its Poiseuille run)"], ratio_rows)
        for label, vals in ratio_values.items():
            vals.sort()
            z_min = min((1 - v) / e for _, v, e, _ in vals)
            below = z_min > 2
            falling = len(vals) >= 2 and all(vals[i][1] - vals[i + 1][1] > 0 for i in range(len(vals) - 1))
            text = (f"- **Verdict:** {label}: v̄_z/u(r) = " + ", ".join(f"{pm(v, e)} at r/R = {r:g}" for r, v, e, _ in vals)
                    + (f": below 1 everywhere (by {z_min:.0f} σ or more)" if below else ": not below 1 everywhere")
                    + (" and falling towards the wall, as in the paper's Fig. 11" if falling and below else ""))
            near = [x for x in vals if x[0] <= 0.3 + 1e-9]
            if len(near) >= 2 and near[0][0] == 0:
                # the error of u is common to both radii (one Poiseuille run) and cancels in the difference
                (_, v0, _, e0), (r1, v1, _, e1) = near[0], near[-1]
                d, de = v0 - v1, math.hypot(e0, e1)
                text += (f"; near the axis it falls by {pm(d, de)} from r/R = 0 to {r1:g} (the error of v̄_z "
                         "alone: that of u cancels) "
                         + ("— flat within 2 σ, as the paper's Fig. 11 near the axis" if not resolved(d, de) else
                            f"— {d / v0 * 100:.1f} % of its axis value, {sigmas(d / de)}: resolved, and "
                            + ("small, as the paper's nearly horizontal curves near the axis" if d / v0 < 0.05
                               else "larger than the paper's nearly horizontal curves near the axis")))
            elif 0.0 not in [x[0] for x in vals]:
                need = " and ".join(f"{x:g}" for x in (0.0, 0.15) if x not in [v[0] for v in vals])
                text += f" (from {len(vals)} radii; the flat part near the axis needs r/R = {need} too)"
            self.w(text + ".")
        self.w()
        self.re_independence()
        if rows:
            self.table(["curve", "size", "v̄_z(0) (σ_mean)", "u_max of the Poiseuille fit (σ_mean)",
                        "lag 1 − v̄_z(0)/u_max", "CPU h (with its Poiseuille run)"], rows)
            self.w("Velocities in lattice units (lc per MPCD time unit).")
            self.w()

        done = False
        drawn_lags = []     # (label, a, lag, error, fitted prefactor, exponent) for the figure
        for (ch, mg) in sorted({(k[0], k[1]) for k in lag}):
            items = sorted((k[2], v) for k, v in lag.items() if k[0] == ch and k[1] == mg and v.value > 0)
            if len(items) >= 2:
                a = np.array([x[0] for x in items])
                # one Poiseuille run's u_max normalises every lag of the channel, so its error is shared:
                # the fit takes the errors of v̄_z alone, and u_max ± σ_u moves all lags together (the
                # exponent's shift is added as a second error, not fitted away through the power law)
                v = np.array([x[1].v_axis.mean for x in items])
                sv = np.array([x[1].v_axis.error for x in items])
                u = items[0][1].u_max
                fit = fit_power_law(1 - v / u.mean, a, y_err=sv / u.mean, absolute_sigma=True)
                ex, stat = fit.exponents[0], fit.exponents_err[0]
                shifted = [fit_power_law(1 - v / (u.mean + d), a, y_err=sv / u.mean).exponents[0]
                           for d in (u.error, -u.error)]
                shared = abs(shifted[0] - shifted[1]) / 2
                exe = math.hypot(stat, shared)
                cpu = sum(x[1].cpu_hours for x in items) - (len(items) - 1) * self.flows[ch].point.cpu_hours
                cells = "–".join(f"{x * ch[0] / ch[2]:.1f}" for x in (a.min(), a.max()))
                z = (ex - PAPER['lag_exponent']) / exe
                # the resolution systematic (SPEC §8): against the hydrodynamic radius a_h = a − δ the
                # exponent of these sizes is lower, and lower still in cells of 1/2.5 the paper's; the
                # paper's 1.68, fitted at R = 25, lc = 1.25 over the same a/R, carried to a_h likewise
                a_h = a - HYDRODYNAMIC_DEFICIT_LC * ch[2] / ch[0]
                fit_h = fit_power_law(1 - v / u.mean, a_h, y_err=sv / u.mean, absolute_sigma=True)
                ex_h = float(fit_h.exponents[0])
                paper_h = hydrodynamic_exponent(PAPER["lag_exponent"], a, PAPER_FLUID["R"], PAPER_FLUID["lc"])
                z_h = (ex_h - paper_h) / exe
                self.w(f"- **Verdict (lag exponent):** Re = {ch[3]:g}, {force_text(mg)}, "
                       f"{size_text(*ch[:3])}: 1 − v̄_z(0)/u_max ∝ (a/R)^{ex:.2f} ± {exe:.2f} from {len(items)} "
                       f"sizes a/R (σ_mean: {stat:.2f} from v̄_z, {shared:.2f} from the u_max all of them share"
                       f"{f'; χ² {fit.chi2:.1f} for {fit.dof} dof' if fit.dof else ''}); paper {PAPER['lag_exponent']} "
                       "(no error given): " + agreement(z) + " statistically. The spheres are "
                       f"{cells} cells here and {PAPER_FLUID['R'] / PAPER_FLUID['lc'] * a.min():.1f}–"
                       f"{PAPER_FLUID['R'] / PAPER_FLUID['lc'] * a.max():.1f} in the paper, and the hydrodynamic "
                       f"radius lies {HYDRODYNAMIC_DEFICIT_LC} lc below a (the drag of a fixed sphere, "
                       "docs/validation.md): against a_h = a − "
                       f"{HYDRODYNAMIC_DEFICIT_LC} lc the exponent is {ex_h:.2f} ± {exe:.2f} here and the paper's "
                       f"{PAPER['lag_exponent']} becomes {paper_h:.2f}: " + agreement(z_h)
                       + f" — the resolution systematic ({ex - ex_h:.2f} here, {PAPER['lag_exponent'] - paper_h:.2f} "
                       f"in the paper) is as large as the statistical error; {cpu:.2f} CPU h.")
                # the two readings of the sphere's radius decide differently: the resolution systematic,
                # not the statistics, sets the verdict
                verdict = (agreement(z) + ", statistical error only" if resolved(z) == resolved(z_h) else
                           f"cannot tell: {agreement(z)} against a, {agreement(z_h)} against a_h; the "
                           "hydrodynamic-radius correction is as large as the error")
                self.summarize("11", f"lag exponent of 1 − v̄_z(0)/u_max ∝ (a/R)^γ, {force_text(mg)}, "
                               f"{size_text(*ch[:3])}", f"{PAPER['lag_exponent']} (no error given)",
                               f"{pm(ex, exe)} against a; {ex_h:.2f} against a_h = a − {HYDRODYNAMIC_DEFICIT_LC} lc, "
                               f"where the paper's becomes {paper_h:.2f}", verdict)
                self.cost_rows.append((f"Fig. 11 lag exponent, {force_text(mg)}, {size_text(*ch[:3])}", cpu))
                drawn_lags.append((f"{force_text(mg)}, Re = {ch[3]:g}, {size_text(*ch[:3])}", a,
                                   np.array([x[1].value for x in items]), np.array([x[1].error for x in items]),
                                   fit.prefactor, ex))
                done = True
        if drawn_lags:
            self.lag_figure(drawn_lags)
        if not done:
            self.summarize("11", "lag exponent γ", f"{PAPER['lag_exponent']}", "—", "cannot tell (one a/R on the axis)")
            self.w("**Lag exponent: cannot tell** — it needs the held sphere on the axis at two a/R or more "
                   f"(paper: 1 − v̄_z(0)/u_max ∝ (a/R)^{PAPER['lag_exponent']}).")
        self.w()
        self.w("Paper: v̄_z/u(r) < 1 everywhere, flat near the axis, falling towards the wall, more for larger "
               "spheres.")
        self.w()

    def re_independence(self):
        """The paper (text on Fig. 11): v̄_z/u(r) of one a/R is the same at Re = 20 and 40. Here, per
        curve pair at two Re, the weighted mean over their shared radii of the difference of v̄_z/u(r):
        each radius's own error from v̄_z, plus the error of each channel's u, which all its radii
        share (added once, to the mean)."""
        groups: Dict[Tuple, List[Tuple[float, float, float, float, float]]] = {}
        for lo, hi in same_point_pairs(self.points, "re"):
            a, b = velocity_ratio(self.flows, lo, parts=True), velocity_ratio(self.flows, hi, parts=True)
            if a is None or b is None:
                continue
            groups.setdefault((lo.key.curve(), hi.key.re), []).append(
                (lo.key.r, b[0] - a[0], math.hypot(a[1], b[1]), 0.5 * (a[0] + b[0]) * math.hypot(a[2], b[2]),
                 lo.cpu_hours + hi.cpu_hours))
        for (curve, re_hi), items in sorted(groups.items()):
            items.sort()
            d, de = weighted_mean([(x[1], x[2]) for x in items])
            shared = float(np.mean([x[3] for x in items]))
            err = math.hypot(de, shared)
            chi2 = sum(((x[1] - d) / x[2]) ** 2 for x in items)
            _, R, L, lc, re_lo, a, mg = curve
            name = f"a/R = {a:g}, {force_text(mg)}, {size_text(R, L, lc)}, Re = {re_lo:g} against {re_hi:g}"
            self.w(f"- **Re independence of v̄_z/u(r)** ({name}; r/R = {', '.join(f'{x[0]:g}' for x in items)}): "
                   f"higher − lower Re = {pm(d, err)} weighted over the radii (σ: v̄_z of each radius, "
                   f"{fmt_g(shared, 2)} from the two flows' u, shared by every radius; χ² of the radii about "
                   f"the mean {chi2:.1f} for {len(items) - 1} dof); paper: the same at Re = 20 and 40: "
                   + ("disagrees" if resolved(d, err) else "agrees within 2 σ") + f" ({sigmas(d / err)}); "
                   f"{sum(x[4] for x in items):.2f} CPU h.")
            self.summarize("11", f"v̄_z/u(r) independent of Re, {name}", "the same at Re = 20 and 40",
                           f"Δ = {pm(d, err)}", agreement(d / err))
        if groups:
            self.w()

    def lag_figure(self, lags):
        """The paper's Fig. 11 inset: 1 − v̄_z(0)/u_max against a/R on log axes, the fit and the
        paper's slope through the fit's middle."""
        plt = self.plt()
        fig, ax = plt.subplots(figsize=(4.6, 3.4))
        for label, a, y, ye, pref, ex in lags:
            pts = ax.errorbar(a, y, ye, fmt="o", ms=4, capsize=2, label=f"{label}: ± σ_mean")
            aa = np.geomspace(a.min() * 0.9, a.max() * 1.1, 20)
            ax.plot(aa, pref * aa**ex, "-", lw=1, color=pts[0].get_color(), label=f"fit: exponent {ex:.2f}")
            mid = math.sqrt(a.min() * a.max())
            paper = PAPER["lag_exponent"]
            ax.plot(aa, pref * mid**ex * (aa / mid) ** paper, ":", lw=1.2, color="k",
                    label=f"slope {paper} (paper), through the fit's middle")
        ax.set_xscale("log")
        ax.set_yscale("log")
        from matplotlib.ticker import FuncFormatter, NullFormatter

        plain = FuncFormatter(lambda v, _: f"{v:g}")
        ax.set_xticks(sorted({float(x) for _, a, *_ in lags for x in a}))
        ax.xaxis.set_major_formatter(plain)
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_major_formatter(plain)
        # minor ticks labelled at 2, 3 and 5 of each decade only (the 9 beside the decade's 1 collides)
        ax.yaxis.set_minor_formatter(FuncFormatter(
            lambda v, _: f"{v:g}" if v > 0 and round(v / 10 ** math.floor(math.log10(v))) in (2, 3, 5) else ""))
        ax.set_xlabel("a / R")
        ax.set_ylabel("1 − v̄_z(0) / u_max")
        ax.set_title("Lag of the held sphere on the axis (paper: Fig. 11 inset)", fontsize=9)
        legend_below(ax)
        fig.tight_layout()
        self.save(fig, "fig11_lag", "Lag against sphere size")

