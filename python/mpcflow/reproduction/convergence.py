"""The error of the main observables against the CPU time of the runs behind them."""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..plotting import legend_below
from ..stats import blocking_analysis, fit_power_law, in_inverse_sqrt_regime
from .document import Document
from .results import Point
from .text import fmt_g


def error_against_time(p: Point, col: str, scale: float):
    """(CPU seconds, error, A, free exponent, its error, the error of each error) of a point's error
    on growing parts of its data — the first k of its N runs, each cut to its first n samples — or
    None when a run has fewer than 64 samples."""

    runs = [p.series(i)[col] * scale for i in range(p.n)]
    S = min(r.size for r in runs)
    if S < 64:
        return None
    # the held sphere's errors use Jonsson's criterion, as its tables do (campaign.run_error)
    criterion = "jonsson" if p.key.kind == "constrained" else "lee"
    cpu_run = np.mean([float(r["cpu_seconds"]) for r in p.rows])
    ns = np.unique(np.geomspace(32, S, 4).astype(int))
    t, err, err_e = [], [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        blocked = {n: [blocking_analysis(r[:n], criterion=criterion) for r in runs] for n in ns}
        for k in range(1, len(runs) + 1):
            for n in ns:
                b = blocked[n][:k]
                e = math.sqrt(sum(x.error**2 for x in b)) / k
                t.append(k * n / S * cpu_run)
                err.append(e)
                rel = float(np.mean([x.error_err / x.error for x in b if x.error > 0]))
                err_e.append(e * rel / math.sqrt(k))
    order = np.argsort(t)
    t, err, err_e = np.array(t)[order], np.array(err)[order], np.array(err_e)[order]
    fix = fit_power_law(err, t, y_err=err_e, absolute_sigma=False, fixed_exponents={0: -0.5})
    # the free exponent needs independent runs: the cuts of one run share its samples, and their
    # scatter about the fit says nothing about its error
    free = fit_power_law(err, t, y_err=err_e, absolute_sigma=False) if len(t) >= 3 and len(runs) >= 2 else None
    return (t, err, float(fix.prefactor), float(free.exponents[0]) if free else math.nan,
            float(free.exponents_err[0]) if free else math.nan, err_e)


class ConvergenceSection(Document):
    """The error of the main observables against CPU time."""

    def error_time(self):
        self.w("## Error against run time")
        self.w()
        self.w("For a point with N runs of S samples, the first n samples of each of its first k runs give the "
               "error of the mean (Σ εᵢ(n)²)^½/k (blocking) at the CPU time k·(n/S)·(CPU seconds of a run; the ν "
               "calibration, paid once per fluid and not per error, is left out), for "
               "k = 1 … N and four n from 32 to S (the parts overlap, so the points are correlated), times the "
               "factor the point's pool scales σ_mean by (header), so that the last point is the tables' "
               "σ_mean. The fit σ = A t^−½ is drawn; the CPU time a target error needs is carried from the "
               "point's error now along t^−½ (the shortest parts can have blocking errors that are still low, "
               "which would pull A down), and only where the free exponent puts the point in the t^−½ regime "
               "(−0.5 within 3 of its errors or 0.15); elsewhere there is no prediction.")
        self.w()
        series = []
        for c in self.curves:
            for p in c.points:
                if p.key.r in (0.0, 0.3):
                    series.append((f"{c.name()}, r/R = {p.key.r:g}", p, "lift_force",
                                   1.0 / p.force_unit,
                                   p.inflation("lift_force_scaled")))
        for p in self.free:
            series.append((f"free Re = {p.key.re:g}, a/R = {p.key.a:g}, {p.key.force()}, {p.key.size()}",
                           p, "r", 1.0 / p.key.R, 1.0))
        rows = []
        plt = self.plt()
        # one panel per observable: the lift of the held sphere, ⟨r⟩ of the free one
        fig, axes = plt.subplots(1, 2 if self.free else 1, figsize=(12 if self.free else 6.4, 4.4), squeeze=False)
        panels = {"lift_force": axes[0][0], "r": axes[0][-1]}
        for label, p, col, scale, k in series:
            sw = error_against_time(p, col, scale)
            if sw is None:
                continue
            ax = panels[col]
            t, err, A, expo, expo_err, err_e = sw
            err, err_e, A = err * k, err_e * k, A * k
            # past the ten colours of the cycle, the next ten series take another marker
            marker = "os^vD"[len(ax.containers) // 10 % 5]
            pts = ax.errorbar(t / 3600, err, err_e, fmt=marker, ms=4, capsize=2, label=label)
            color = pts[0].get_color()
            single = not math.isfinite(expo)      # one run: no free exponent (error_against_time)
            ok = single or in_inverse_sqrt_regime(expo, expo_err)
            # the t^−½ fit only where the error is in that regime (where the table predicts)
            if ok:
                tt = np.geomspace(t.min(), t.max(), 20)
                ax.plot(tt / 3600, A / np.sqrt(tt), "-", lw=0.8, color=color)
                tx = np.geomspace(t.max(), t.max() * 8, 10)
                ax.plot(tx / 3600, A / np.sqrt(tx), ":", lw=0.8, color=color)
            preds = []
            for target in (0.1, 0.05) if col == "lift_force" else (0.01, 0.005):
                if not ok:
                    preds.append("no prediction")
                elif err[-1] <= target:
                    preds.append(f"{target:g}: reached")
                else:
                    # σ ∝ t^−½ from the point's own error now (the tables' σ_mean), not from the fit's A:
                    # the short parts the fit also uses can have blocking errors that are still low
                    preds.append(f"{target:g} in {t[-1] * (err[-1] / target) ** 2 / 3600:.2f}")
            if not ok:
                preds[-1] += ("; the error has not settled into t^−½ on these few blocks, so the blocking "
                              "error of this point may itself be low")
            # A in units of the observable × CPU h^½ (t in CPU hours)
            rows.append([label + (": f/(ρν²)" if col == "lift_force" else ": ⟨r⟩/R"),
                         f"{fmt_g(err[-1], 2)} after {t[-1] / 3600:.2f} CPU h", f"{A / 60:.3f}",
                         "— (one run)" if single else f"{expo:.2f} ± {expo_err:.2f}"
                         + ("" if ok else " (not −½: no prediction)")] + preds)
        if not rows:
            plt.close(fig)
            self.w("No series long enough yet (64 samples a run at least).")
            self.w()
            return
        titles = {"lift_force": "(a) σ_mean of f_lift/(ρν²), held sphere",
                  "r": "(b) σ_mean of ⟨r⟩/R, free sphere"}
        n = max(len(ax.get_legend_handles_labels()[1]) for ax in panels.values())
        fig.set_size_inches(fig.get_size_inches()[0], 4.4 + 0.17 * n + 0.2)
        for col, ax in panels.items():
            if col == "r" and not self.free:
                continue
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("CPU hours spent on the point")
            ax.set_ylabel("σ_mean (bars: error of the blocking error)")
            ticks = [x for x in (0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50)
                     if ax.get_xlim()[0] <= x <= ax.get_xlim()[1]]
            ax.set_xticks(ticks, [f"{x:g}" for x in ticks])
            ax.yaxis.set_major_formatter(lambda y, _: f"{y:g}")
            ax.yaxis.set_minor_formatter(lambda y, _: f"{y:g}" if round(y / 10 ** math.floor(math.log10(y)))
                                         in (2, 5) else "")
            ax.set_title(titles[col], fontsize=9)
            legend_below(ax, grow=False)
        fig.suptitle("Error against CPU time (solid: the fit σ = A t^−½, dotted: its extrapolation, drawn "
                     "where the free exponent is −½ within its error; A and the exponent in the table)", fontsize=10)
        fig.tight_layout()
        self.save(fig, "error_vs_time", "Error against CPU time")
        self.table(["observable", "σ_mean now", "A of σ = A t^−½ (CPU h^½)", "free exponent (−0.5 expected)",
                    "CPU h in all to a target error (σ now × (t/t now)^−½)", "CPU h in all to half that target"],
                   rows)
