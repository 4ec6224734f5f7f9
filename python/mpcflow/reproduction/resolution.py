"""The resolution bias: the reduced campaign's lift and axial velocity against the paper-size
anchors at the same r/R, with the confounds named."""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import chi2 as chi2_dist

from .document import Document
from .results import same_point_pairs, velocity_ratio, weighted_mean
from .text import pm, resolved, sentence, sigmas


class ResolutionSection(Document):
    """The reduced size against the paper-size anchors."""

    def resolution(self):
        self.w("## Resolution bias: the reduced size against the paper's resolution")
        self.w()
        pairs = same_point_pairs(self.points, "resolution")
        if not pairs:
            self.summarize("—", "resolution bias", "no number; 0.8–0.9 expected (SPEC §8, not the paper)", "—", "cannot tell (no anchor runs)")
            self.w("No held-sphere point at both sizes yet: the reduced campaign's resolution bias **cannot be "
                   "told** (SPEC §8 expects the lift 10–20 % low at a = 2.4–3.6 lc). The `anchors` campaign "
                   "runs a/R = 0.3 at R = 25, lc = 1.25 at three radii around r_eq.")
            self.w()
            return
        self.w(self._resolution_confounds(pairs))
        self.w()
        rows = []
        for small, big in pairs:
            fs, fb = small.est("lift_force_scaled"), big.est("lift_force_scaled")
            if resolved(fb.mean, fb.error) and resolved(fs.mean, fs.error):
                ratio = fs.mean / fb.mean
                ratio_txt = pm(ratio, abs(ratio) * math.hypot(fs.error / fs.mean, fb.error / fb.mean))
            else:
                ratio_txt = "— (a lift below 2 σ)"
            qs, qb = velocity_ratio(self.flows, small), velocity_ratio(self.flows, big)
            lag_txt = (f"{pm(*qs)} / {pm(*qb)} (difference {sigmas((qs[0] - qb[0]) / math.hypot(qs[1], qb[1]))})"
                       if qs and qb else "— (no Poiseuille run of both channels)")
            rows.append([f"Re = {small.key.re:g}, a/R = {small.key.a:g}, r/R = {small.key.r:g}, {small.key.force()}",
                         f"{small.key.size()}: {fs.fmt()}", f"{big.key.size()}: {fb.fmt()}",
                         pm(fs.mean - fb.mean, math.hypot(fs.error, fb.error)),
                         ratio_txt, lag_txt, f"{small.cpu_hours + big.cpu_hours:.2f}"])
            self.cost_rows.append((f"resolution a/R = {small.key.a:g} r/R = {small.key.r:g}",
                                   small.cpu_hours + big.cpu_hours))
        self.table(["point", "f/(ρν²) reduced (σ_mean)", "f/(ρν²) paper resolution (σ_mean)",
                    "reduced − paper resolution", "ratio reduced / paper resolution",
                    "v̄_z/u(r) reduced / paper resolution", "CPU h"], rows)
        # A ratio is a measured bias only where the paper-size lift itself is resolved (> 2 σ);
        # elsewhere the difference says whether the two sizes agree, not by how much they differ.
        said, ratios = [], []
        for small, big in pairs:
            fs, fb = small.est("lift_force_scaled"), big.est("lift_force_scaled")
            diff, err = fs.mean - fb.mean, math.hypot(fs.error, fb.error)
            z = abs(diff) / err if err > 0 else math.inf
            where = f"r/R = {small.key.r:g}"
            if resolved(fb.mean, fb.error) and resolved(fs.mean, fs.error):
                ratio = fs.mean / fb.mean
                rerr = abs(ratio) * math.hypot(fs.error / fs.mean, fb.error / fb.mean)
                ratios.append((ratio, rerr))
                said.append(f"{where}: the reduced lift is {pm(ratio, rerr)} times the one at the paper's resolution (the sizes "
                            f"differ by {z:.1f} σ)")
            else:
                weak, which = (fb, "at the paper's resolution") if not resolved(fb.mean, fb.error) else (fs, "reduced")
                blind = 0.2 * abs(fb.mean) < err
                said.append(f"{where}: the sizes are consistent ({z:.1f} σ apart, difference {pm(diff, err)}), "
                            f"but the lift {which} ({weak.fmt()}) is not resolved, so no ratio is measured"
                            + (f"; a 10–20 % bias would be {0.1 * abs(fb.mean):.2g}–{0.2 * abs(fb.mean):.2g} "
                               "here, below the difference's error: this point cannot see it yet" if blind else ""))
        text = "- **Verdict (resolution):** " + "; ".join(said) + ". "
        if ratios:
            q, qe = weighted_mean(ratios)
            small = pairs[0][0]
            expect = self.spec_ratio(small.key.a * small.key.R / small.key.lc)
            from_one, from_spec = (q - 1) / qe, (q - expect) / qe
            # one bias for every radius? the ratios' χ² about their weighted mean
            chi2 = float(sum(((r - q) / e) ** 2 for r, e in ratios))
            dof = len(ratios) - 1
            p_one = float(chi2_dist.sf(chi2, dof)) if dof > 0 else math.nan
            differ = dof > 0 and p_one < 0.05
            self.summarize("—", "resolution bias: lift at R = 12 over R = 25",
                           f"no number; {expect:.2f} expected (SPEC §8, not the paper)", pm(q, qe),
                           (f"the ratios differ between radii (χ² = {chi2:.1f} for {dof} dof, p = {p_one:.2g}): "
                            "no single bias; the wall gap, L and Ma differ too (section)" if differ else
                            ("a bias" if resolved(from_one) else "no bias resolved")
                            + ("; SPEC's value excluded" if resolved(from_spec) else "")
                            + (f"; the ratios of the radii marginally differ (p = {p_one:.2g}), so the mean may "
                               "hide a bias that depends on r" if dof > 0 and p_one < 0.1 else "")))
            text += (f"**Measured** ratio reduced / paper resolution: {pm(q, qe)} ({len(ratios)} point"
                     f"{'s' if len(ratios) > 1 else ''} with both lifts resolved), {sigmas(from_one)} from 1 "
                     f"(no bias) and {sigmas(from_spec)} from the {expect:.2f} that SPEC §8 expects at "
                     f"a = {small.key.a * small.key.R / small.key.lc:.1f} lc: "
                     + ("a bias, " + ("the reduced lift stronger" if q > 1 else "the reduced lift weaker")
                        if resolved(from_one) else
                        "no bias resolved; " + ("SPEC's expectation is excluded at 2 σ"
                                                 if resolved(from_spec) else
                                                 f"SPEC's expectation is not excluded either: an error of "
                                                 f"{(1 - expect) / 2:.2g} on the ratio would tell the two apart"))
                     + "." + (f" But the ratios differ between the radii beyond their errors (χ² = {chi2:.1f} for "
                              f"{dof} dof about their mean, p = {p_one:.2g}): their mean is no single bias, and "
                              "where the gap to the wall is one or two cells the ratio measures that gap's "
                              "resolution as much as the sphere's." if differ else
                              (f" The ratios agree with one bias (χ² = {chi2:.1f} for {dof} dof, p = {p_one:.2g}"
                               + (": marginal, so the mean may hide a bias that depends on the radius" if p_one < 0.1
                                  else "") + ")." if dof > 0 else "")))
        else:
            self.summarize("—", "resolution bias: lift at R = 12 over R = 25",
                           "no number; 0.8–0.9 expected (SPEC §8, not the paper)", "—",
                           "cannot tell (no lift resolved at both sizes)")
            text += ("**Cannot tell** the bias yet: it needs a point where the lift is resolved at both sizes "
                     "(nearer the wall, where the lift is stronger, or more runs; paper-size points so far: "
                     "r/R = " + ", ".join(f"{big.key.r:g}" for _, big in pairs) + ").")
        self.w(text)
        lags = [(velocity_ratio(self.flows, a, parts=True), velocity_ratio(self.flows, b, parts=True)) for a, b in pairs]
        lags = [(qs, qb) for qs, qb in lags if qs and qb]
        if lags:
            # the v̄_z errors average down over the radii; the two channels' u errors are common to all
            # radii, so they enter once, not averaged
            d, de_v = weighted_mean([(qs[0] - qb[0], math.hypot(qs[1], qb[1])) for qs, qb in lags])
            common = math.hypot(np.mean([qs[0] for qs, _ in lags]) * lags[0][0][2],
                                np.mean([qb[0] for _, qb in lags]) * lags[0][1][2])
            de = float(math.hypot(de_v, common))
            self.w(f"- **Verdict (resolution, axial velocity):** v̄_z/u(r) reduced − paper resolution = {pm(d, de)} "
                   f"(weighted over {len(lags)} radii, {sigmas(d / de)}): "
                   + ("the coarser sphere lags the flow " + ("less" if d > 0 else "more") + ", by "
                      f"{abs(d) * 100:.1f} % of u(r)" + (" — as a hydrodynamic radius a fraction of a cell "
                                                         "below a would make it (SPEC §8)" if d > 0 else "")
                      if resolved(d, de) else "no difference resolved") + ".")
        self.w()

    @staticmethod
    def spec_ratio(a_cells: float) -> float:
        """The lift ratio SPEC §8 expects of a sphere of `a_cells` cells against the paper's 6: 10 % low
        at 3.6 cells, 20 % at 2.4 (linear between, held at the ends)."""
        return float(np.clip(0.8 + (a_cells - 2.4) / 1.2 * 0.1, 0.8, 0.9))

    def _resolution_confounds(self, pairs) -> str:
        """What else differs between the two sizes of each pair than the cells per sphere."""
        small, big = pairs[0]
        parts = [f"the anchors ({big.key.size()}) differ from the reduced campaign ({small.key.size()}) in more "
                 f"than the cells per sphere (a = {small.key.a * small.key.R / small.key.lc:.1f} against "
                 f"{big.key.a * big.key.R / big.key.lc:.1f} lc)"]
        if small.key.L / small.key.R != big.key.L / big.key.R:
            parts.append(f"the channel is {small.key.L / small.key.R:g} R against {big.key.L / big.key.R:g} R long "
                         "(the paper's is 10 R)")
        fs, fb = self.flow_for(small.key), self.flow_for(big.key)
        if fs and fb:
            parts.append(f"Ma is {fs.mach:.2f} against {fb.mach:.2f}")
        gaps = sorted({(b.key.r, (1 - b.key.r - b.key.a) * s.key.R / s.key.lc,
                        (1 - b.key.r - b.key.a) * b.key.R / b.key.lc) for s, b in pairs})
        near = [g for g in gaps if g[1] < 2.0]
        if near:
            parts.append("near the wall the gap R − r − a is " + ", ".join(
                f"{gs:.1f} against {gb:.1f} cells at r/R = {r:g}" for r, gs, gb in near)
                + ", so a ratio there also measures how the thin gap is resolved, not only the a³ of SPEC §8")
        return sentence(parts) + ". A ratio is a measured bias only where both lifts are resolved (> 2 σ)."
