"""Fig. 2: the Poiseuille flow of the empty channel: the parabola, the wall slip, the realised Re
and Ma against the paper's Table 1."""

from __future__ import annotations

import math

import numpy as np

from .document import Document
from .paper import PAPER, PAPER_MACH
from .text import pm, sentence


class FlowSection(Document):
    """Fig. 2 and the realised Re and Ma."""

    def fig02(self):
        self.w("## Fig. 2: Poiseuille flow, wall slip, realised Re and Ma")
        self.w()
        if not self.flows:
            self.w("No Poiseuille runs in the results yet: **cannot tell**. The campaign's `poiseuille-*` "
                   "sweeps give them.")
            self.w()
            return
        plt = self.plt()
        fig, (ax, axr) = plt.subplots(2, 1, figsize=(6, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
        # the wall, where the slip is: an inset in the corner the profile leaves empty
        axw = ax.inset_axes([0.63, 0.6, 0.35, 0.36])
        rows, verdicts, low = [], [], []
        for n_flow, (_, fl) in enumerate(sorted(self.flows.items())):
            p = fl.point
            R = p.key.R
            # profiles of one shape lie on each other (u/u_max is the same parabola): one marker each
            mk = "osD^v"[n_flow % 5]
            prof = [p.series(i) for i in range(p.n)]
            # each bin at its root-mean-square radius, where the fit u = A - B <r^2> evaluates it
            r_rms = np.sqrt(0.5 * (prof[0]["r_inner"] ** 2 + prof[0]["r_outer"] ** 2))
            u = np.mean([s["velocity"] for s in prof], axis=0)
            ue = np.sqrt(np.sum([s["velocity_error"] ** 2 for s in prof], axis=0)) / len(prof)
            um = fl.u_max.mean
            lab = f"Re = {p.key.re:g}, {p.key.size()} ({p.n} run{'s' if p.n != 1 else ''})"
            line = ax.errorbar(r_rms / R, u / um, ue / um, fmt=mk, ms=3, mfc="none" if n_flow % 2 else None,
                               label=lab + ": bins ± σ_mean")
            rr = np.linspace(0, r_rms.max(), 100)
            ax.plot(rr / R, fl.u(rr) / um, "-", color=line[0].get_color(), lw=1,
                    label=f"fit A − B r², Re = {p.key.re:g}, R = {R:g}: slip {100 * fl.slip.mean:.2f} % of u_max "
                          "(dashed: to the wall)")
            rw = np.linspace(r_rms.max(), R, 20)
            ax.plot(rw / R, fl.u(rw) / um, "--", color=line[0].get_color(), lw=1)
            color = line[0].get_color()
            axr.errorbar(r_rms / R, (u - fl.u(r_rms)) / ue, 1.0 + 0 * u, fmt=mk, ms=3, color=color,
                         mfc="none" if n_flow % 2 else None)
            near = r_rms / R > 0.9
            axw.errorbar(r_rms[near] / R, u[near] / um, ue[near] / um, fmt=mk, ms=3, color=color,
                         mfc="none" if n_flow % 2 else None)
            rz = np.linspace(0.9 * R, R, 30)
            axw.plot(rz / R, fl.u(rz) / um, "-", lw=1, color=color)
            axw.errorbar([1.0], [fl.slip.mean], [fl.slip.error], fmt="D", ms=4, mfc="white", color=color,
                         capsize=2)
            design_mach = float(p.rows[0].get("mach", math.nan))
            fit_chi2 = float(np.mean([r["fit.reduced_chi2"] for r in p.rows]))
            slip_len = 0.5 * R * fl.slip.mean / p.key.lc
            slip_len_err = 0.5 * R * fl.slip.error / p.key.lc
            rows.append([f"{p.key.re:g}", p.key.size(), f"{pm(100 * fl.slip.mean, 100 * fl.slip.error)} %",
                         pm(slip_len, slip_len_err), pm(fl.reynolds_realised, fl.reynolds_realised_error),
                         f"{fl.mach:.3f} (design {design_mach:.3f})", f"{fl.nu:.4f} ± {fl.nu_error:.4f}",
                         f"{float(p.rows[0].get('nu_formula', math.nan)):.4f}",
                         f"{fit_chi2:.2f}", f"{p.cpu_hours:.2f}"])
            if float(f"{fit_chi2:.2f}") < 0.5:
                low.append(f"{p.key.size()}, Re = {p.key.re:g}")
            self.cost_rows.append((f"Fig. 2 Re = {p.key.re:g}, {p.key.size()}", p.cpu_hours))
            pct, err = 100 * fl.slip.mean, 100 * fl.slip.error
            paper_size = p.key.R == 25 and p.key.lc == 1.25
            verdicts.append((paper_size, p.key, pct, err, slip_len, slip_len_err))
        axw.axhline(0, color="k", lw=0.6)
        axw.set_xlim(0.9, 1.008)
        axw.set_ylim(-0.005, 0.14)
        axw.tick_params(labelsize=6)
        axw.set_xlabel("r / R", fontsize=6, labelpad=1)
        axw.set_ylabel("u_z / u_max", fontsize=6, labelpad=1)
        axw.text(0.04, 0.06, "at the wall\n◇: slip u(R)/u_max", transform=axw.transAxes, fontsize=6)
        ax.set_ylabel("u_z(r) / u_max (fit)")
        ax.set_title("Poiseuille profile of the campaign's channels", fontsize=10)
        ax.legend(fontsize=7, loc="lower left")
        ax.set_xlim(0, 1.02)
        ax.set_ylim(0, 1.08)
        axr.axhline(0, color="k", lw=0.6)
        axr.set_xlabel("r / R  (bins at their rms radius)")
        axr.set_ylabel("(u − fit) / σ")
        fig.tight_layout()
        self.save(fig, "fig02_poiseuille", "Poiseuille profile")
        self.table(["Re (nominal)", "size", "slip u(R)/u_max (σ_mean)", "slip length / lc",
                    "Re realised = 2R u_max/ν", "Ma = u_max/c_s", "ν measured (calibration; lc²/τ)", "ν formula (lc²/τ)",
                    "χ²/dof of the parabola", "CPU h"], rows)
        self.w("Paper: slip " + PAPER["slip"] + "; Table 1 (R = 25, formula ν): Re = 10, 20, 30 at "
               "lc = 1.25 give Ma = 0.10, 0.19, 0.29, Sc = 8.3, ν = 0.62; Re = 40 at lc = 1 gives Ma = 0.26, "
               "Sc = 5.6, ν = 0.42. " + self._mach_note() + " The realised Re is above the nominal one by the "
               "slip (u_max includes it); with the formula ν, as in the paper, it would be a further "
               "(ν_formula/ν)² − 1 higher.")
        self.w()
        if low:
            self.w("The parabola's χ²/dof (mean over the runs) is well below 1 at " + "; ".join(low) + ": the "
                   "profile bins scatter less about the parabola than their errors say, while the run-to-run "
                   "χ² of u_max is above its dof (header). A fluctuating total flow does both: it moves all "
                   "bins together, so the residuals about the fitted shape do not show it, and the fit's "
                   "u_max error, which treats the bins as independent, misses it; the header's factor "
                   "restores it in the errors of u_max and of the slip.")
            self.w()
        self.w(self._slip_verdict(verdicts))
        for paper, k, pct, err, _, _ in verdicts:
            if paper:
                ok = 0.5 - 2 * err <= pct <= 1.5 + 2 * err
                self.summarize("2", f"wall slip u(R)/u_max, Re = {k.re:g}", "≈ 1 %", f"{pm(pct, err)} % ({k.size()})",
                               "agrees" if ok else "disagrees")
        self.w()

    @staticmethod
    def _slip_verdict(items) -> str:
        """One verdict for all channels: the slip length in cells, and the slip at the paper's size
        (measured there, or carried there from the reduced size by a slip length fixed in cells)."""
        lengths = ", ".join(f"{pm(ls, lse)} ({k.size()}, Re = {k.re:g})" for _, k, _, _, ls, lse in items)
        text = f"- **Verdict (slip):** slip length u(R) R / (2 u_max lc) = {lengths} cells. "
        at_paper = [(k, pct, err) for paper, k, pct, err, _, _ in items if paper]
        if at_paper:
            parts = []
            for k, pct, err in at_paper:
                ok = 0.5 - 2 * err <= pct <= 1.5 + 2 * err
                parts.append(f"at the paper's size (Re = {k.re:g}) the slip is {pm(pct, err)} % of u_max: "
                             + ("agrees with the paper's ≈ 1 % (read as 0.5–1.5 %)" if ok else
                                "disagrees with the paper's ≈ 1 % (read as 0.5–1.5 %)"))
            return text + sentence(parts) + "."
        # the slip length in cells carries the slip to the paper's R = 25, lc = 1.25 (mean free paths
        # differ: λ/lc = 0.1/lc)
        _, k, _, _, ls, lse = items[0]
        pred, pred_err = 100 * 2 * ls * 1.25 / 25.0, 100 * 2 * lse * 1.25 / 25.0
        return (text + f"The same slip length in the paper's channel (R = 25, lc = 1.25) gives "
                f"{pm(pred, pred_err)} %: " + ("consistent with" if 0.5 <= pred <= 1.5 else "not") +
                " the paper's ≈ 1 %, if the slip length is fixed in cells; the campaign `anchors` measures "
                "it at the paper's size.")

    def _mach_note(self) -> str:
        notes, why = [], {}
        for _, fl in sorted(self.flows.items()):
            p = fl.point
            paper = PAPER_MACH.get(p.key.re)
            if paper is None or (p.key.R, p.key.lc) == (25.0, 1.25):
                continue
            nu_paper = [row[6] for row in PAPER["table1"] if row[3] == p.key.re][0]
            notes.append(f"at {p.key.size()}, Re = {p.key.re:g}, Ma = {fl.mach:.3f} is {fl.mach / paper:.2f} times "
                         f"the paper's {paper:g}")
            why[(p.key.R, round(fl.nu / nu_paper, 2))] = nu_paper
        if not notes:
            return ""
        reasons = "; ".join(f"at R = {R:g}, R is {R / 25:.2f} of the paper's 25, which raises Ma, and ν is "
                            f"{r:.2f} of its {nu:g}, which lowers it" for (R, r), nu in sorted(why.items()))
        text = "; ".join(notes) + f" (Ma = Re ν / (2 R c_s): {reasons})."
        return sentence([text])
