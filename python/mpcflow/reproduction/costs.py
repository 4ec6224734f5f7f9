"""The report's closing tables: the CPU hours behind each figure, and what each shipped campaign
has spent and still needs (the paper's whole grid at its own size among them)."""

from __future__ import annotations

import os

from ..campaign import campaign_names, load_campaign, plan_totals
from .document import Document
from ..params import MACH_MAX
from .paper import PAPER_FLUID, PAPER_MACH
from .text import fmt_g


class CostSection(Document):
    """What the figures cost and what is left; last, as the figures' sections add the cost rows."""

    def costs(self):
        self.w("## What each figure cost")
        self.w()
        self.w(f"CPU hours of the runs behind each figure (calibration included). A run serves several "
               f"figures (a held sphere's run gives Figs. 9–12, a Poiseuille run Figs. 2 and 11), so the rows "
               f"add up to more than the {sum(p.cpu_hours for p in self.points):.2f} CPU h of all runs.")
        self.w()
        self.table(["figure / curve", "CPU h"], [[n, f"{h:.2f}"] for n, h in self.cost_rows])

    def left(self):
        """What each shipped campaign has spent and still needs at the rates of the recorded runs
        (``mpcflow reproduce NAME --plan``), the paper's whole grid at its own size among them."""
        roots = sorted({os.path.dirname(os.path.abspath(d)) for d in self.results_dirs})
        if len(roots) != 1:
            return
        rows, open_rows = [], []
        for name in campaign_names():
            c = load_campaign(name)
            # no scratch folder: only what the results hold counts as done
            t = plan_totals(c, os.path.join(roots[0], name, "no-scratch"), os.path.join(roots[0], name))
            if t.spent > 0:
                for sweep, (figs, n, lo, hi) in t.open_sweeps.items():
                    open_rows.append([f"`{name}`", f"`{sweep}`", ", ".join(figs), n, f"{lo:.1f}", f"{hi:.1f}"])
            rows.append([f"`{name}`", c.description, f"{t.finished}/{t.points}", f"{t.spent:.1f}",
                         f"{t.left_min:.1f}", f"{t.left_max:.1f}",
                         _wall(t.left_min / 2, t.left_max / 2)])
        self.w("## What is left, and the paper at its own size")
        self.w()
        self.w("Per shipped campaign, from its plan (`mpcflow reproduce NAME --plan`): the CPU hours of its "
               "recorded runs and those it still needs, at the CPU seconds per particle-step of the recorded "
               "runs. \"Left\" is the range between every open point stopping at its minimum number of runs "
               "and none reaching its target error. The runs are independent: on a cluster "
               "(`--dask ADDRESS`) the days divide by the number of 2-core machines.")
        self.w()
        self.table(["campaign", "what it runs", "points finished", "CPU h spent", "CPU h left (min_runs)",
                    "CPU h left (no target reached)", "left, on one 2-core machine"], rows)
        if self.open_costs:
            self.w("What the open verdicts would cost, by the sections' own estimates (beside the plans above: "
                   "an estimate beyond a plan's CPU hours is not settled by running that plan):")
            self.w()
            self.table(["open verdict", "CPU h (estimate)", "basis"],
                       [[what, fmt_g(h, 2) if h < 100 else f"{h:.0f}", basis] for what, h, basis in self.open_costs])
        # the paper's higher Re at the reduced size: Ma = Re ν/(2 R c_s) grows with Re at fixed R and ν
        for fl in sorted(self.flows.values(), key=lambda f: (f.point.key.R, f.point.key.re)):
            k = fl.point.key
            if k.R < PAPER_FLUID["R"] and k.re == max(f.point.key.re for f in self.flows.values()
                                                        if f.point.key.R == k.R):
                higher = [re for re in sorted(PAPER_MACH) if re > k.re]
                over = [(re, fl.mach * re / k.re) for re in higher if fl.mach * re / k.re >= MACH_MAX]
                if over:
                    self.w(f"At {k.size()} the measured Ma = {fl.mach:.2f} at Re = {k.re:g} grows as Re: "
                           + ", ".join(f"{ma:.2f} at Re = {re:g}" for re, ma in over)
                           + f", beyond the method's Ma < {MACH_MAX:g} (a scene there is refused without "
                           "`run.allow_outside_bounds`), so "
                           "the paper's Re dependence beyond these is for the paper-size campaign.")
                    self.w()
        if open_rows:
            self.w("The open sweeps of the campaigns that have results, in the order they run (the sweeps' "
                   "priority; `mpcflow reproduce NAME --only SWEEP[:POINT]` runs one of them, or one point):")
            self.w()
            self.table(["campaign", "sweep", "for", "open points", "CPU h (min_runs)", "CPU h (no target reached)"],
                       open_rows)


def _wall(lo: float, hi: float) -> str:
    """Wall hours as hours, or as days beyond two."""
    if hi > 48:
        return f"{lo / 24:.0f}–{hi / 24:.0f} days"
    return f"{lo:.1f}–{hi:.1f} h" if hi > lo else f"{lo:.1f} h"
