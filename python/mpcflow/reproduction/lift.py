"""Figs. 9 and 10: the lift force of the held sphere against r/R, r_eq, the force on the sphere
(free or with M g), the exponent m, the Re² collapse and the channel-length check."""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..stats import fit_power_profile, fit_scale
from ..plotting import legend_below
from .document import Document
from .paper import PAPER
from .results import PARABOLA_RADII, Est, force_text, same_point_pairs, size_text
from .text import Z_RESOLVED, fmt_g, pm, resolved, sentence, sigmas, telling_agreement


#: the exponent m from the lift at this r/R (the paper fits r/R ≤ 0.2) of these sizes a/R
M_RADIUS = 0.15
M_SIZES = (0.3, 0.4, 0.5)
#: σ_m that tells the paper's m = 3.13 from the asymptotic 4 at 2 σ
M_TELL = (PAPER["m_asymptotic"] - PAPER["m"]) / 2


class LiftSection(Document):
    """Figs. 9 and 10, the force on the sphere, the Re² collapse and the channel-length check."""

    def fig09(self):
        self.w("## Fig. 9: lift force f_lift/(ρν²) against r/R; r_eq")
        self.w()
        if not self.curves:
            self.w("No held-sphere runs in the results yet: cannot tell.")
            self.w()
            return
        rows = []
        for c in self.curves:
            f, e, ests = c.lift()
            r = c.r
            zc = c.crossing()
            axis = [x for x, rr in zip(ests, r) if rr == 0]
            axis_txt = (f"{pm(axis[0].mean, axis[0].error)} ({abs(axis[0].mean) / axis[0].error:.1f} σ from 0)"
                        if axis and axis[0].error > 0 else "not run")
            z_out = [x.mean / x.error for x, rr in zip(ests, r) if rr > 0 and x.error > 0 and x.mean > 0]
            if zc is not None:
                r_eq = f"{zc.fmt_with_systematic()}; a crossing in {100 * zc.fraction:.0f} % of the draws"
                if not z_out or max(z_out) < 2:
                    r_eq += "; not established: the outward lift is below 2 σ"
            else:
                off = [(x.mean / x.error) for x, rr in zip(ests, r) if rr > 0 and x.error > 0]
                r_eq = ("— (no point off the axis yet)" if not off else
                        f"beyond the radii run (r/R ≤ {r.max():g}: no inward lift yet; largest f/σ {max(off):+.1f})"
                        if min(off) > -Z_RESOLVED and max(off) >= Z_RESOLVED else
                        f"no off-axis zero (largest f/σ at r > 0: {max(off):+.1f})")
            ns = [x.n for x in ests]
            runs_txt = f"{min(ns)}" if min(ns) == max(ns) else f"{min(ns)}–{max(ns)}"
            spreads = [x.spread for x in ests if x.n >= 2 and math.isfinite(x.spread)]
            spread_txt = fmt_g(float(np.median(spreads)), 2) if spreads else "— (single runs)"
            span = f"{r.min():g}–{r.max():g}" if len(r) > 1 else f"{r[0]:g}"
            rows.append([c.label(), c.key.size(), len(r), span, runs_txt, spread_txt, axis_txt, r_eq,
                         f"{c.cpu_hours:.2f}"])
            self.cost_rows.append((f"Fig. 9 {c.name()}", c.cpu_hours))
        self._fig09_figure()
        self.table(["curve", "size", "points", "r/R range", "runs per point",
                    "σ eq. 11 of f/(ρν²), median over points (the paper's error bars)", "f(0)/(ρν²) (must be 0; σ_mean)",
                    "r_eq/R (σ: the lifts drawn within their σ_mean; interpolation: |parabola − linear|)", "CPU h"], rows)
        self.w("Paper (Fig. 9, R = 25): f > 0 near the axis, one stable zero r_eq, negative and diverging "
               "towards the wall; magnitude grows with Re and a/R; r_eq agrees with r_max of P(r). The paper "
               "gives no number for r_eq in its text (only the curves).")
        self.w()
        for c in self.curves:
            f, e, ests = c.lift()
            zc = c.crossing()
            branch = []
            if zc is not None:
                i = zc.i
                inner, outer = f[i] / e[i], -f[i + 1] / e[i + 1]
                v = (f"{c.name()}: the mean lift crosses zero from + to − between r/R = {c.r[i]:g} "
                     f"({sigmas(inner)}) and {c.r[i + 1]:g} ({sigmas(-outer)}); linear interpolation puts r_eq/R "
                     f"at {zc.fmt()} (σ from drawing every lift within its error; {100 * zc.fraction:.0f} % of "
                     f"the draws cross; first-order σ of the two points alone {zc.linear_error:.3f})")
                if math.isfinite(zc.parabola):
                    v += (f"; a weighted parabola through the {min(PARABOLA_RADII, int(np.sum(c.r > 0)))} radii "
                          f"nearest it crosses at {zc.parabola:.3f}, so the interpolant moves r_eq by "
                          f"{zc.interpolation_error:.3f}, the systematic beside σ")
                # each branch on its own: the outward lift inside r_eq (which makes r_eq an off-axis zero)
                # and the inward lift outside it, by their strongest point
                z = np.where(e > 0, f / np.where(e > 0, e, 1), 0.0)
                out_z = [(zz, rr) for zz, rr in zip(z, c.r) if rr > 0 and zz > 0]
                in_z = [(-zz, rr) for zz, rr in zip(z, c.r) if rr > 0 and zz < 0]
                for name, items in (("outward", out_z), ("inward", in_z)):
                    zb, rb = max(items) if items else (0.0, math.nan)   # no point with an error: no z
                    branch.append((zb >= Z_RESOLVED, f"the {name} branch is " + (
                        f"established ({zb:.1f} σ at r/R = {rb:g})" if zb >= Z_RESOLVED else
                        f"not yet resolved (at most {zb:.1f} σ, at r/R = {rb:g}"
                        + (", just under 2 σ)" if zb >= 1.95 else ")"))))
                v += ". " + sentence(t for _, t in branch)
                if not branch[0][0]:
                    zb, rb = max(out_z)
                    pt = [q for q in c.points if q.key.r == rb][0]
                    # σ ∝ t^-½ at the present mean: 2 σ needs (2/z)² times the CPU time spent on the point
                    more = pt.cpu_hours * ((2.0 / zb) ** 2 - 1) if zb > 0 else math.inf
                    self.open_costs.append((f"Fig. 9 outward branch, {c.name()}", more,
                                            f"2 σ at r/R = {rb:g} if the mean holds"))
                    v += (", so the off-axis zero, which needs a resolved outward lift near the axis, is not "
                          f"established: at the present mean, 2 σ at r/R = {rb:g} needs about {fmt_g(more, 2)} CPU h "
                          "more (if the mean holds)")
                elif not branch[1][0]:
                    v += ", so the sign change is not established: more runs outside r_eq would tell"
                elif len(c.r) < 4 or 0.0 not in c.r:
                    need = [x for x in (0.0, 0.15, 0.4, 0.6) if x not in c.r]
                    v += (f". The shape of the paper's Fig. 9 (zero on the axis, outward inside r_eq, steeply "
                          f"inward near the wall) cannot be told from {len(c.r)} points; the radii "
                          f"{', '.join(f'{x:g}' for x in need)} would tell")
                else:
                    v += (": a resolved outward lift inside r_eq and inward lift outside it, with the axis "
                          "point: the shape of the paper's Fig. 9")
            else:
                pos = [x.mean / x.error for x, rr in zip(ests, c.r) if rr > 0 and x.error > 0]
                if pos and min(pos) > -Z_RESOLVED and max(pos) >= Z_RESOLVED:
                    v = (f"{c.name()}: outward lift resolved ({max(pos):+.1f} σ) at the radii run so far "
                         f"(r/R ≤ {c.r.max():g}); no inward lift resolved yet, so r_eq is not bracketed (a "
                         "radius further out would tell)")
                    short = f"r_eq beyond the radii run so far, r/R ≤ {c.r.max():g}"
                else:
                    v = (f"{c.name()}: no sign change from + to − at r > 0 in {len(c.r)} points; largest "
                         f"f/σ_mean at r > 0 is {max(pos):+.1f}" if pos else f"{c.name()}: too few points")
                    short = "no sign change" if pos else "too few points"
                inner = float(c.r[c.r > 0].min()) if np.any(c.r > 0) else math.nan
                if pos and max(pos) < Z_RESOLVED:
                    v += (": the lift points to the axis (or is zero within errors) everywhere measured, so "
                          "this sphere focuses on the axis, not on an annulus" if inner <= M_RADIUS else
                          f": the lift points to the axis (or is zero within errors) at every radius run, but "
                          f"the innermost is r/R = {inner:g}; nearer the axis nothing is measured, so whether "
                          f"it focuses on the axis or on an annulus cannot be told yet (r/R = {M_RADIUS:g} "
                          "would tell)")
            self.w(f"- **Verdict:** {v}.")
            if zc is not None:
                shape = ("outward and inward branches established: the paper's shape" if all(ok for ok, _ in branch)
                         else "outward branch not established" if not branch[0][0]
                         else "inward branch not established")
                here = zc.fmt() + (f" (interpolation ± {zc.interpolation_error:.3f})"
                                   if math.isfinite(zc.parabola) else "")
                self.summarize("9", f"r_eq/R, {c.name()}", "an off-axis zero (no number given)", here, shape)
            elif not (len(c.r) == 1 and c.r[0] > 0):
                # (a single radius off the axis is no curve: a point run for another check, e.g. the
                # channel length, which has its own row)
                self.summarize("9", f"r_eq/R, {c.name()}", "an off-axis zero (no number given)", "—",
                               f"cannot tell yet ({short})")
        self.w()

    def _fig09_figure(self):
        """Fig. 9 in four panels, each varying one thing: (a) the size a/R at the reference channel,
        force-free, Re = 20 (the paper's Fig. 9); (b) the same zoomed on the outward branch; (c) what
        else was run at Re = 20 (M g, the paper's resolution, the channel length) beside the reference
        curve of the same a/R; (d) the Reynolds number beside Re = 20 of the same a/R."""
        plt = self.plt()
        panels = fig09_panels(self.curves)
        sizes = sorted({c.key.a for c in self.curves})
        a_color = {a: f"C{i % 10}" for i, a in enumerate(sizes)}
        fig, axes = plt.subplots(2, 2, figsize=(11, 8.2))
        other = iter(f"C{i % 10}" for i in range(len(sizes), len(sizes) + 20))
        for ax, (title, members, zoom, by_size) in zip(axes.flat, panels):
            tops = []
            for c, label, reference in members:
                color = a_color[c.key.a] if reference or by_size else next(other)
                ls = ":" if c.key.re < 20 else "-" if c.key.mg else "--"
                _draw_lift(ax, c, color, ls, label)
                f, e, _ = c.lift()
                tops += [fi + ei for fi, ei, ri in zip(f, e, c.r) if ri > 0 and fi > 0]
            if zoom:
                top = max([0.5] + tops) * 1.25
                ax.set_ylim(-top, top)
                for c, _, _ in members:
                    f, _, _ = c.lift()
                    for ri, fi in zip(c.r, f):
                        if fi < -top:
                            ax.annotate(f"↓ {fi:.1f}".replace("-", "−"), (ri, -top), xytext=(0, 4), textcoords="offset points",
                                        ha="center", fontsize=7)
            ax.axhline(0, color="k", lw=0.6)
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("r / R")
            ax.set_ylabel("f_lift / (ρ ν²)")
            if members:
                ax.legend(fontsize=7, loc="lower left", frameon=False)
            else:
                ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center")
        fig.suptitle("Lift force on the held sphere (> 0: away from the axis; bars ± σ_mean; hollow: a single run;\n"
                     "dashed: force-free, solid: with M g, dotted: Re = 10; lines through f(0) = 0, the symmetry "
                     "value; diamonds: r_eq ± σ, open squares at Re = 10)", fontsize=9)
        fig.tight_layout()
        self.save(fig, "fig09_lift", "Lift force against r/R")

    def force_convention(self):
        pairs = {}
        for c in self.curves:
            pairs.setdefault((c.key.R, c.key.L, c.key.lc, c.key.re, c.key.a), {})[c.key.mg] = c
        both = {k: v for k, v in pairs.items() if len(v) == 2}
        self.w("## The force on the sphere: force-free (the paper's choice) against M g")
        self.w()
        if not both:
            self.w("No curve measured both ways yet: cannot tell.")
            self.w()
            return
        rows = []
        for (R, L, lc, re, a), d in sorted(both.items()):
            ff, mg = d[False], d[True]
            common = sorted(set(ff.r) & set(mg.r))
            for rr in common:
                qf = [p for p in ff.points if p.key.r == rr][0]
                qg = [p for p in mg.points if p.key.r == rr][0]
                pf, pg = qf.est("lift_force_scaled"), qg.est("lift_force_scaled")
                vf, vg = qf.est("axial_velocity"), qg.est("axial_velocity")
                diff = pg.mean - pf.mean
                de = math.hypot(pg.error, pf.error)
                rows.append([size_text(R, L, lc), f"{re:g}", f"{a:g}", f"{rr:g}", f"{pf.fmt()} ({pf.n})",
                             f"{pg.fmt()} ({pg.n})", f"{pm(diff, de)} ({sigmas(diff / de)})", vf.fmt(), vg.fmt(),
                             f"{qf.cpu_hours + qg.cpu_hours:.2f}"])
        self.table(["size", "Re", "a/R", "r/R", "f/(ρν²) force-free (runs)", "f/(ρν²) with M g (runs)",
                    "with M g − force-free", "v̄_z force-free", "v̄_z with M g", "CPU h"], rows)
        self.w("Errors are σ_mean; v̄_z in lattice units (lc per MPCD time unit). The two conventions run "
               "with the same seeds at each radius; the error of a difference assumes independent runs, "
               "which the test of the runs that share a seed (in the report's opening) supports.")
        self.w()
        for (R, L, lc, re, a), d in sorted(both.items()):
            zcs = {}
            txt = []
            for mg in (False, True):
                c = d[mg]
                zcs[mg] = c.crossing()
                zc = zcs[mg]
                txt.append(f"{c.key.force()}: " + (f"the mean lift crosses from + to − at r_eq/R = {zc.fmt()}"
                                                    if zc else "no + → − sign change at r > 0"))
            line = f"- Re = {re:g}, a/R = {a:g}, {size_text(R, L, lc)}: " + "; ".join(txt) + "."
            if zcs[False] and zcs[True]:
                dz = zcs[True].r - zcs[False].r
                dze = math.hypot(zcs[True].error, zcs[False].error)
                line += (f" The two r_eq differ by {dz:+.3f} ± {dze:.3f} ({abs(dz) / dze:.1f} σ)"
                         + (": not resolved." if not resolved(dz, dze) else "."))
            ff, mg = d[False], d[True]
            dv = []
            for rr in sorted(set(ff.r) & set(mg.r)):
                vf = [p for p in ff.points if p.key.r == rr][0].est("axial_velocity")
                vm = [p for p in mg.points if p.key.r == rr][0].est("axial_velocity")
                dv.append((vm.mean / vf.mean - 1, f"{100 * (vm.mean / vf.mean - 1):+.1f} % at r/R = {rr:g} "
                           f"({abs(vm.mean - vf.mean) / math.hypot(vm.error, vf.error):.0f} σ)"))
            if dv:
                how = ("faster" if all(x > 0 for x, _ in dv) else "slower" if all(x < 0 for x, _ in dv)
                       else "at a different speed")
                line += (f" With M g the held sphere moves {how} along the channel: v̄_z "
                         + ", ".join(t for _, t in dv) + ".")
            line += (" Whether each convention gives the paper's annulus is read off the free sphere's P(r) "
                     "(the annulus verdicts under Fig. 12), not off the held sphere's r_eq alone.")
            self.w(line)
        self.w()

    def fig10(self):
        self.w("## Fig. 10: the exponent m of f_lift ∝ (a/R)^m near the axis; the Re² collapse")
        self.w()

        rows, fits = [], []
        groups: Dict[Tuple, List[Tuple[float, Est]]] = {}
        for c in self.curves:
            for p in c.points:
                if 0 < p.key.r <= 0.2 + 1e-9:
                    groups.setdefault((c.key.R, c.key.L, c.key.lc, c.key.re, c.key.mg, p.key.r), []).append(
                        (c.key.a, p.est("lift_force_scaled"), p.cpu_hours))
        for k, items in sorted(groups.items()):
            items = [(a, e, h) for a, e, h in items if e.error > 0]
            if len({a for a, _, _ in items}) < 2 or not any(e.mean > 0 for _, e, _ in items):
                continue
            a = np.array([x[0] for x in items])
            y = np.array([x[1].mean for x in items])
            ye = np.array([x[1].error for x in items])
            # in f itself, with m's profile likelihood: the smallest sphere's lift is about 1 σ, where a
            # fit in ln f and its first-order σ would misstate the (skewed) interval
            fit = fit_power_profile(a, y, ye)
            fits.append((k, fit))
            cpu = sum(x[2] for x in items)
            rows.append([size_text(*k[:3]), f"{k[3]:g}", force_text(k[4]), f"{k[5]:g}",
                         "; ".join(f"{x[0]:g}: {x[1].fmt()}" for x in items), _m_text(fit),
                         f"{fit.chi2:.1f} for {fit.dof} dof" if fit.dof > 0 else "—", f"{PAPER['m']}",
                         f"{fit.sigmas_from(PAPER['m']):+.1f} σ", f"{cpu:.2f}"])
            self.cost_rows.append((f"Fig. 10 m at r/R = {k[5]:g}, Re = {k[3]:g}, {size_text(*k[:3])}", cpu))
        for k, fit in fits:
            z = fit.sigmas_from(PAPER["m"])
            # it agrees only where it also tells the paper's m from the asymptotic 4 (2 σ from it)
            z4 = fit.sigmas_from(PAPER["m_asymptotic"])
            self.summarize("10", f"exponent m at r/R = {k[5]:g}, Re = {k[3]:g}, {force_text(k[4])}, {size_text(*k[:3])}",
                           f"{PAPER['m']}", _m_text(fit),
                           telling_agreement(z, z4, f"Asmolov's {PAPER['m_asymptotic']:g}")
                           + ("" if resolved(z) or resolved(z4) else
                              f" {PAPER['m']} from {PAPER['m_asymptotic']:g} (σ_m ≤ {M_TELL:.2f} would; its cost: "
                              "What is left)"))
        if not fits:
            self.summarize("10", "exponent m of f ∝ (a/R)^m near the axis", f"{PAPER['m']}", "—",
                           "cannot tell (its cost: What is left)")
        if rows:
            self.table(["size", "Re", "force", "r/R", "f/(ρν²) at each a/R (σ_mean)",
                        "m (f = A (a/R)^m in f; Δχ² = 1 interval)", "χ²", "paper m", "difference (Δχ²)",
                        "CPU h"], rows)
        else:
            self.w("No held sphere has been run at 0 < r/R ≤ 0.2 with a positive mean lift at two a/R or more yet: "
                   "**cannot tell**. "
                   "It needs the held sphere at r/R = 0.1–0.2 for a/R = 0.3, 0.4, 0.5 at one Re "
                   "(paper: m = 3.13 from r/R ≤ 0.2; finite elements 3.28, Asmolov's asymptotics 4).")
            self.w()
        if not any(f.error < M_TELL for _, f in fits):
            self.m_cost()
        # the collapse figure scales by the most precise fitted m (or the paper's, without a fit)
        best = min(fits, key=lambda kf: kf[1].error) if fits else None
        m = best[1].exponent if best and math.isfinite(best[1].exponent) else PAPER["m"]
        m_from = f"fitted at r/R = {best[0][5]:g}, Re = {best[0][3]:g}" if best else "paper"
        have = self.curves
        if len({c.key.re for c in have}) >= 2 or len({c.key.a for c in have}) >= 2:
            plt = self.plt()
            # scaled with the paper's m and with the m fitted here (a collapse by its own fit alone would
            # be circular); the paper claims the collapse for r/R <= 0.2 (shaded)
            scalings = [(PAPER["m"], "the paper's")] + ([(m, m_from)] if best else [])
            fig, axes = plt.subplots(1, len(scalings), figsize=(6 * len(scalings), 4.4), squeeze=False)
            for ax, (mm, what) in zip(axes[0], scalings):
                for c in have:
                    f, e, _ = c.lift()
                    s = c.key.re**2 * c.key.a**mm
                    colour, style = self.curve_style(c.key)
                    # as in Fig. 9: markers measured, the line through f(0) = 0 (the symmetric lift)
                    ax.plot(c.r, c.symmetric_lift()[0] / s, style, lw=1, color=colour, label=self.curve_label(c.key))
                    ax.errorbar(c.r, f / s, e / s, fmt="o", ms=3, capsize=2, lw=1, color=colour)
                ax.axvspan(0, 0.2, color="0.92", zorder=0)
                ax.axhline(0, color="k", lw=0.6)
                ax.set_xlabel("r / R")
                ax.set_ylabel(f"f_lift / (ρν² Re² (a/R)^{mm:.2f})   (± σ_mean)")
                ax.set_title(f"m = {mm:.2f} ({what})", fontsize=9)
            fig.suptitle(f"Lift over Re² (a/R)^m (paper eq. 12): the curves fall on one another where the "
                         f"scaling holds; shaded: r/R ≤ 0.2, where the paper claims it (reference size "
                         f"{self.reference_size()})", fontsize=9)
            legend_below(axes[0][0])
            fig.tight_layout()
            self.save(fig, "fig10_collapse", "Lift scaled by Re² (a/R)^m")
        self.re_collapse()
        self.w()

    def m_cost(self):
        """What resolving m would cost: the lift at r/R = M_RADIUS expected from the smallest sphere's
        measured near-axis lift (linear in r there, f odd in r) carried to a/R = M_SIZES by the paper's
        m (or measured, where a size is resolved there), with the error of one run measured at each
        size (or the smallest sphere's where a size has no run), gives σ_m of N runs per size from the
        weighted fit in logarithms (first order)."""
        rows, crude = [], []
        by_group: Dict[Tuple, List] = {}
        for c in self.curves:
            by_group.setdefault((c.key.channel(), c.key.mg), []).append(c)
        for (ch, mg), cs in sorted(by_group.items()):
            # the smallest sphere with a positive lift near the axis (a size run only on the axis has none)
            for base in sorted(cs, key=lambda c: c.key.a):
                near = [(p.key.r, p.est("lift_force_scaled")) for p in base.points
                        if 0 < p.key.r <= 0.35 + 1e-9 and p.n > 0]
                near = [(r, e) for r, e in near if e.mean > 0 and e.error > 0]
                if near:
                    break
            else:
                continue
            r1, e1 = min(near, key=lambda x: x[0])
            slope = e1.mean / r1

            measured = {c.key.a: _per_run(c) for c in cs}
            sig0, h0 = measured[base.key.a]
            a = np.array(M_SIZES)
            f = slope * M_RADIUS * (a / base.key.a) ** PAPER["m"]
            # a size already resolved at M_RADIUS (> 2 σ) enters with its measured lift
            seen = []
            for k, size in enumerate(a):
                at = [p.est("lift_force_scaled") for c in cs if c.key.a == size for p in c.points
                      if abs(p.key.r - M_RADIUS) < 1e-9 and p.n > 0]
                seen.append(bool(at) and at[0].mean > 0 and resolved(at[0].mean, at[0].error))
                if seen[-1]:
                    f[k] = at[0].mean
                    if size != base.key.a and abs(r1 - M_RADIUS) > 1e-9:
                        # a crude m from the two near-axis slopes f/r (f ∝ r assumed up to r1); at
                        # r1 = M_RADIUS it would be the fit of the table above through two points
                        q = (at[0].mean / M_RADIUS) / slope
                        qe = q * math.hypot(at[0].error / at[0].mean, e1.error / e1.mean)
                        crude.append(f"{force_text(mg)}, {size_text(*ch[:3])}: a/R = {base.key.a:g} → {size:g} "
                                     f"gives m ≈ {math.log(q) / math.log(size / base.key.a):.1f} ± "
                                     f"{qe / q / math.log(size / base.key.a):.1f}")
            sig = np.array([measured.get(x, (sig0, h0))[0] for x in a])
            hours = np.array([measured.get(x, (sig0, h0))[1] for x in a])
            w = (f / sig) ** 2               # 1/σ²(ln f) of one run per size
            x = np.log(a)
            xb = np.sum(w * x) / np.sum(w)
            sigma_m1 = 1 / math.sqrt(np.sum(w * (x - xb) ** 2))
            n = math.ceil((sigma_m1 / M_TELL) ** 2)
            self.open_costs.append((f"Fig. 10 exponent m, Re = {ch[3]:g}, {force_text(mg)}, {size_text(*ch[:3])}",
                                    n * hours.sum(), f"σ_m = {M_TELL:.2f}: {n} runs per size at r/R = {M_RADIUS:g}"))
            rows.append([size_text(*ch[:3]), f"{ch[3]:g}", force_text(mg),
                         f"{base.key.a:g}: {pm(e1.mean, e1.error)} at r/R = {r1:g}",
                         ", ".join(fmt_g(v) + (" (measured)" if m else "") for v, m in zip(f, seen)),
                         ", ".join(fmt_g(v, 2) for v in sig),
                         ", ".join(f"{v:g}" for v in a if v not in measured) or "none",
                         f"{n}", f"{n * hours.sum():.0f}"])
        if rows:
            self.w(f"What would tell m: telling the paper's {PAPER['m']} from the asymptotic "
                   f"{PAPER['m_asymptotic']:g} at 2 σ needs σ_m = {M_TELL:.2f} from the lift at r/R = "
                   f"{M_RADIUS:g} of a/R = {', '.join(f'{v:g}' for v in M_SIZES)}. Expected lift: the smallest "
                   "sphere's first positive lift near the axis (its error shown), linear in r, times (a/R)^m with "
                   "the paper's m, or the measured lift where a size is resolved there (> 2 σ); "
                   "error of one run: measured per size (the smallest sphere's where a size has no run yet); "
                   "σ_m from the weighted fit in logarithms (first order, an estimate).")
            self.w()
            self.table(["size", "Re", "force", "measured near the axis (a/R: f/(ρν²))",
                        f"expected f/(ρν²) at r/R = {M_RADIUS:g}", "error of one run", "sizes without a run",
                        "runs per size (in all, not more)", "CPU h (all sizes)"], rows)
        if crude:
            self.w("A crude m from the near-axis slope f/r of the smallest sphere (at its first positive point) and "
                   f"of a size resolved at r/R = {M_RADIUS:g}, assuming f ∝ r that far (not the paper's fit at one "
                   "r/R, and first order in the errors): " + "; ".join(crude) + ".")
            self.w()

    def re_collapse(self):
        """The Re² scaling of Fig. 10 (f/(ρν²) = Re² (a/R)^m f_g(r), paper eq. 12): per pair of lift
        curves of one a/R, force and size at two Re, the lower curve fitted as a multiple t of the
        higher one over their shared radii off the axis (errors in both, :func:`mpcflow.stats.fit_scale`):
        n = ln(1/t)/ln(Re₂/Re₁), Re² gives t = (Re₁/Re₂)²; the fit's χ² says whether the two curves
        have one shape at all (the collapse itself)."""
        pairs = [(lo, hi) for lo, hi in same_point_pairs(self.points, "re") if lo.key.r > 0]  # f(0) = 0 by symmetry
        if not pairs:
            self.w("**Verdict (Re² collapse): cannot tell** — it needs one a/R at two Re (the campaign's "
                   "Re = 10 sweeps).")
            self.summarize("10", "Re exponent n of f ∝ Re^n", "2 (near the axis)", "—", "cannot tell (no Re = 10 runs)")
            return
        rows, curves = [], {}
        for lo, hi in pairs:
            fl, fh = lo.est("lift_force_scaled"), hi.est("lift_force_scaled")
            curves.setdefault((lo.key.curve(), hi.key.re), []).append((lo, hi, fl, fh))
            ratio = (hi.key.re / lo.key.re) ** 2
            rows.append([f"a/R = {lo.key.a:g}, r/R = {lo.key.r:g}, {lo.key.force()}", lo.key.size(),
                         f"Re = {lo.key.re:g}: {fl.fmt()}", f"Re = {hi.key.re:g}: {fh.fmt()}",
                         pm(fh.mean / ratio, fh.error / ratio),
                         f"{(fl.mean - fh.mean / ratio) / math.hypot(fl.error, fh.error / ratio):+.1f} σ",
                         f"{lo.cpu_hours + hi.cpu_hours:.2f}"])
        used = {id(p): p for pair in pairs for p in pair}
        self.cost_rows.append(("Fig. 10 Re² collapse", sum(p.cpu_hours for p in used.values())))
        self.table(["point", "size", "f/(ρν²) at the lower Re", "f/(ρν²) at the higher Re",
                    "the higher Re's lift × (Re₁/Re₂)² (Re² scaling)", "lower − scaled", "CPU h"], rows)
        self.w("Errors are σ_mean. Per curve pair, the lower-Re lifts are fitted as t times the higher-Re ones "
               "over all their shared radii off the axis (least χ² with the errors of both; the profile "
               "likelihood of t), so that no single point has to be resolved at both Re: Re² predicts "
               "t = (Re₁/Re₂)², and the fit's χ² asks whether the two curves have one shape (the collapse). "
               f"The paper claims Re² close to the centreline only, so the verdict fits the radii r/R ≤ {NEAR_AXIS:g} "
               "that lie inside r_eq of the higher Re (its outward branch); "
               "the fit over every radius is given beside it, with each radius's share of the weight (near the "
               "wall the gap is about a cell here, and an Re-independent wall force would pull n below 2).")
        self.w()
        for (curve, re_hi), items in curves.items():
            lo0 = items[0][0]
            name = f"a/R = {lo0.key.a:g}, {lo0.key.force()}, {lo0.key.size()}, Re = {lo0.key.re:g} against {re_hi:g}"
            if not all(math.isfinite(fl.error) and fl.error > 0 and math.isfinite(fh.error) for _, _, fl, fh in items):
                self.summarize("10", f"Re exponent n of f ∝ Re^n, {name}", "2 (near the axis)", "—",
                               "cannot tell (a point without an error)")
                continue
            # the paper claims Re² near the centreline only (Fig. 10): that claim is tested on r/R <= 0.3
            # and inside r_eq of the higher Re (its outward branch); the fit over every radius is given
            # beside it, with each radius's share of the weight
            hi_curve = [c for c in self.curves if c.key.curve() == items[0][1].key.curve()]
            zc = hi_curve[0].crossing() if hi_curve else None
            limit = min(NEAR_AXIS, zc.r) if zc is not None else NEAR_AXIS
            near = [it for it in items if it[0].key.r <= limit + 1e-9]
            within = f"r/R ≤ {NEAR_AXIS:g}" + (f" inside r_eq = {zc.r:.3f} of Re = {re_hi:g}"
                                              if zc is not None and zc.r < NEAR_AXIS else "")
            whole = _re_scaling(items, lo0.key.re, re_hi)
            part = _re_scaling(near, lo0.key.re, re_hi) if near else None
            if part is None:
                self.summarize("10", f"Re exponent n of f ∝ Re^n near the axis, {name}", "2 (near the axis)", "—",
                               f"cannot tell (no radius {within} at both Re)")
            else:
                self.summarize("10", f"Re exponent n of f ∝ Re^n near the axis, {name}, r/R = {part['radii']}",
                               "2 (near the axis)", part["n_value"], part["verdict"])
            for label, res in (("near the axis (the paper's claim)", part), ("over every radius run", whole)):
                if res is None:
                    self.w(f"- **Verdict (Re² collapse), {name}, {label}: cannot tell** — "
                           + (f"no radius {within} run at both Re yet." if res is part else
                              "the higher-Re lifts are all zero."))
                    continue
                self.w(f"- **Verdict (Re² collapse), {name}, {label}** (r/R = {res['radii']}; share of the weight "
                       f"in t: {res['shares']}): the lower-Re lifts are t = {res['t']} times the higher-Re ones "
                       f"(Re² gives {res['t_re2']:.3g}; {res['z']:.1f} σ from it by Δχ²); {res['n_text']}; "
                       f"{res['shape']}: {res['verdict']}.")
        self.w()

    def length_check(self):
        self.w("## Channel length: L = 4 R against 10 R")
        self.w()
        pairs = same_point_pairs(self.points, "L")
        if not pairs:
            self.summarize("—", "channel length L = 4 R against 10 R", "10 R (its choice)", "—",
                           "cannot tell (no length-check runs)")
            self.w("No point run at two channel lengths yet: **cannot tell** whether L = 4 R (the reduced "
                   "campaign's, 2.5 times cheaper than the paper's 10 R) changes the lift. The campaign's "
                   "`length-check` sweep runs the largest sphere at L = 10 R.")
            self.w()
            return
        rows, said = [], []
        for short, long_ in pairs:
            fs, fl = short.est("lift_force_scaled"), long_.est("lift_force_scaled")
            d, de = fl.mean - fs.mean, math.hypot(fl.error, fs.error)
            verdict = "no change resolved (within 2 σ)" if not resolved(d, de) else "the length changes the lift"
            rows.append([f"Re = {short.key.re:g}, a/R = {short.key.a:g}, r/R = {short.key.r:g}, {short.key.force()}",
                         f"{short.key.L / short.key.R:g} R: {fs.fmt()} ({fs.n} run{'s' if fs.n != 1 else ''})",
                         f"{long_.key.L / long_.key.R:g} R: {fl.fmt()} ({fl.n} run{'s' if fl.n != 1 else ''})",
                         f"{pm(d, de)} ({sigmas(d / de)})", verdict, f"{short.cpu_hours + long_.cpu_hours:.2f}"])
            self.cost_rows.append((f"length check a/R = {short.key.a:g}", short.cpu_hours + long_.cpu_hours))
            # what the check can see, against the lift of the same sphere along its curve at the short L
            curve = [c for c in self.curves if c.key.curve() == short.key.curve()]
            f_c, e_c, _ = curve[0].lift() if curve else (np.array([]), np.array([]), [])
            out = [(fi, ri) for fi, ri in zip(f_c, curve[0].r if curve else []) if ri > 0 and fi > 0]
            scale = (f"; the largest outward lift of this sphere at L = {short.key.L / short.key.R:g} R is "
                     f"{max(out)[0]:.2f} (r/R = {max(out)[1]:g}), so an effect of L on the outward branch is "
                     + ("excluded" if 2 * de < max(out)[0] else "not excluded by this check")) if out else ""
            if out and 2 * de >= max(out)[0]:
                # σ ∝ t^−½ on both lengths: 2 σ below the outward lift needs (2 σ / f_out)² times the time
                hours = short.cpu_hours + long_.cpu_hours
                self.open_costs.append((f"channel length at a/R = {short.key.a:g}, r/R = {short.key.r:g}",
                                        hours * ((2 * de / max(out)[0]) ** 2 - 1),
                                        f"2 σ of the difference below the outward lift {max(out)[0]:.2f}"))
            said.append(f"a/R = {short.key.a:g} at r/R = {short.key.r:g}: {verdict}; the check would see a change "
                        f"of {2 * de:.2g} ρν² (2 σ) or more{scale}")
            self.summarize("—", f"lift at L = {short.key.L / short.key.R:g} R against {long_.key.L / long_.key.R:g} R, "
                           f"a/R = {short.key.a:g}, r/R = {short.key.r:g}", "10 R (its choice)", pm(d, de),
                           verdict + f"; it would see {2 * de:.2g} (2 σ) or more")
        self.table(["point", "f/(ρν²) short (σ_mean)", "f/(ρν²) long (σ_mean)", "long − short", "verdict", "CPU h"], rows)
        self.w("- **Verdict (channel length):** " + "; ".join(said) + ".")
        self.w()


def fig09_panels(curves) -> List[Tuple[str, List[Tuple[object, str, bool]], bool, bool]]:
    """Fig. 9's four panels as (title, [(curve, legend label, is a reference curve)], zoomed, coloured
    by a/R): the reference channel is the size with the most curves; every curve is in a panel."""
    if not curves:
        return [("", [], False, True)] * 4
    sizes = [c.key.size() for c in curves]
    size = max(set(sizes), key=sizes.count)
    main = [c for c in curves if c.key.size() == size and c.key.re == 20 and not c.key.mg]
    by_a = {c.key.a: c for c in main}
    rest_20 = [c for c in curves if c.key.re == 20 and c not in main]
    rest_re = [c for c in curves if c.key.re != 20]
    sized = [(c, f"a/R = {c.key.a:g}", True) for c in main]
    ref = main[0].key if main else curves[0].key
    what = [name for name, differs in (
        ("the force on the sphere", lambda k: k.mg),
        ("the resolution", lambda k: (k.R, k.lc) != (ref.R, ref.lc)),
        ("the channel length", lambda k: k.L / k.R != ref.L / ref.R)) if any(differs(c.key) for c in rest_20)]

    def beside(rest, label):
        refs = [by_a[a] for a in sorted({c.key.a for c in rest}) if a in by_a]
        return ([(c, label(c) + " (reference)", True) for c in refs]
                + [(c, label(c), False) for c in rest])

    return [
        (f"(a) the size: Re = 20, force-free, {size}", sized, False, True),
        ("(b) as (a), zoomed on the outward branch near the axis", sized, True, True),
        ("(c) " + (", ".join(what) or "nothing else run") + " (Re = 20)",
         beside(rest_20, lambda c: f"a/R = {c.key.a:g}, {c.key.force()}, {c.key.size()}"), False, False),
        (f"(d) the Reynolds number ({size}; zoomed like (b))",
         beside(rest_re, lambda c: f"Re = {c.key.re:g}, a/R = {c.key.a:g}, {c.key.force()}"), True, True),
    ]


def _draw_lift(ax, c, color, ls, label):
    """One lift curve: the line through the symmetric lift (f(0) = 0, what r_eq and the Boltzmann
    route use), the measured points with σ_mean (hollow: a single run, no run-to-run check), r_eq."""
    f, e, ests = c.lift()
    fs, _ = c.symmetric_lift()
    ax.plot(c.r, fs, ls, lw=1, color=color, label=label)
    ax.errorbar(c.r, f, e, fmt="o", ms=4, capsize=2, lw=1, color=color)
    single = np.array([x.n == 1 for x in ests])
    if single.any():
        ax.plot(c.r[single], f[single], "o", ms=4, mfc="white", color=color, zorder=4)
    zc = c.crossing()
    if zc is not None:
        # a square at Re below 20, so that two Re's r_eq of one a/R do not hide each other
        ax.errorbar([zc.r], [0.0], xerr=[zc.error], fmt="s" if c.key.re < 20 else "D", ms=6, color=color,
                    mfc="white" if c.key.re < 20 else color, capsize=3, lw=1.5, zorder=5)


def _per_run(c) -> Tuple[float, float]:
    """(error of the lift of one run, CPU hours of one run) of a curve, means over its points."""
    errs = [p.est("lift_force_scaled").error * math.sqrt(p.n) for p in c.points if p.n > 0]
    hours = [p.cpu_hours / p.n for p in c.points if p.n > 0]
    return float(np.mean(errs)), float(np.mean(hours))


#: the radii (r/R) where the paper claims f ∝ Re² ("close to the centerline", Fig. 10)
NEAR_AXIS = 0.3


def _re_scaling(items, re_lo: float, re_hi: float) -> Optional[Dict[str, object]]:
    """The lower-Re lifts of `items` ((point lo, point hi, Est lo, Est hi) at shared radii) fitted as
    t times the higher-Re ones (:func:`mpcflow.stats.fit_scale`), n = ln(1/t)/ln(Re₂/Re₁), and the
    verdict against Re², which agrees only where it also excludes Re¹ and Re³ (2 σ by Δχ²)."""
    fl = [x[2] for x in items]
    fh = [x[3] for x in items]
    try:
        fit = fit_scale([e.mean for e in fh], [e.error for e in fh], [e.mean for e in fl], [e.error for e in fl])
    except ValueError:   # the higher-Re lifts all exactly zero: nothing to scale
        return None
    ratio = re_lo / re_hi
    log_ratio = -math.log(ratio)
    z = fit.sigmas_from(ratio**2)
    z_alt = {1: fit.sigmas_from(ratio), 3: fit.sigmas_from(ratio**3)}
    # each radius's share of the information on t at the fit: x² / (σ_y² + t² σ_x²)
    info = np.array([h.mean**2 / (lo.error**2 + (fit.scale * h.error) ** 2) for lo, h in zip(fl, fh)])
    shares = ", ".join(f"{x[0].key.r:g}: {100 * w:.0f} %" for x, w in zip(items, info / info.sum()))
    bounded = math.isfinite(fit.lower) and math.isfinite(fit.upper) and fit.lower > 0
    t_text = f"{fmt_g(fit.scale, 3)} (Δχ² = 1: {fmt_g(fit.lower, 2)} to {fmt_g(fit.upper, 2)})"
    if bounded:
        n = math.log(1.0 / fit.scale) / log_ratio
        n_lo, n_hi = math.log(1.0 / fit.upper) / log_ratio, math.log(1.0 / fit.lower) / log_ratio
        n_value = f"{n:.2f} (+{n_hi - n:.2f} −{n - n_lo:.2f})"
        n_text = f"n = {n_value}, its Δχ² = 1 interval"
        width = 0.5 * (n_hi - n_lo)
    else:
        n_value, n_text, width = "unbounded", "the interval of t reaches t ≤ 0: n unbounded", math.inf
    shape = (f"χ² = {fit.chi2:.1f} for {fit.dof} dof (p = {fit.p_value:.2g})" if fit.dof > 0 else
             "one radius: no shape test")
    if z >= Z_RESOLVED:
        verdict = f"disagrees ({z:.1f} σ from Re²)"
    elif fit.dof > 0 and fit.p_value < 0.05:
        verdict = "cannot tell: the curves do not have one shape (p < 0.05)"
    elif min(z_alt.values()) < Z_RESOLVED:
        near_alt = " and ".join(f"Re{'¹' if k == 1 else '³'} ({v:.1f} σ)" for k, v in z_alt.items() if v < Z_RESOLVED)
        verdict = (f"consistent ({z:.1f} σ from Re²), but {near_alt} not excluded either: cannot tell"
                   + (f" (n is known to ±{fmt_g(width, 2)})" if math.isfinite(width) else ""))
    else:
        verdict = f"agrees ({z:.1f} σ from Re²)"
    return {"radii": ", ".join(f"{x[0].key.r:g}" for x in items), "shares": shares, "t": t_text,
            "t_re2": ratio**2, "z": z, "n_value": n_value, "n_text": n_text, "shape": shape, "verdict": verdict}


def _m_text(fit) -> str:
    """m with its Δχ² = 1 interval (asymmetric), or the side it is unbounded on."""
    up = f"+{fit.upper - fit.exponent:.2f}" if math.isfinite(fit.upper) else "+∞"
    down = f"−{fit.exponent - fit.lower:.2f}" if math.isfinite(fit.lower) else "−∞"
    return f"{fit.exponent:.2f} ({up} {down})"
