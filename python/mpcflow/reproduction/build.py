"""The whole report: every section in the order a reader meets them, written to ``reproduction.md``."""

from __future__ import annotations

import os
import shutil
from typing import Sequence

from ..errors import ParameterError
from .convergence import ConvergenceSection
from .costs import CostSection
from .distribution import DistributionSection
from .document import FIG_DIR, REPORT
from .flow import FlowSection
from .lift import LiftSection
from .overview import Overview
from .resolution import ResolutionSection
from .results import find_results, load_points
from .velocity import VelocitySection


class Reproduction(Overview, FlowSection, LiftSection, VelocitySection, DistributionSection, ResolutionSection,
                   ConvergenceSection, CostSection):
    """The report: one section class per part of the paper, each a `Document` (the state and the
    helpers they share); `build` writes them in the reader's order. Sections compute their own
    numbers from the points (the pairs and ratios they share live in `results`); only the cost
    rows accumulate across sections, so `costs` comes after every figure."""

    def build(self) -> str:
        self.header()
        self.units()
        self.sizes()
        self.fig02()
        self.fig09()
        self.force_convention()
        self.fig10()
        self.fig11()
        self.fig12()
        self.length_check()
        self.resolution()
        self.error_time()
        self.costs()
        self.left()
        self.insert_summary()
        return "\n".join(self.lines).rstrip() + "\n"

    def insert_summary(self):
        """The verdicts of every section, in one table after the report's opening."""
        head = ["## Summary: the paper's results beside mpcflow's", "",
                "Each row is a verdict of the section of its figure (where its basis, its error kind and "
                "its CPU hours are given); \"cannot tell\" rows say there what would tell. Sizes: R = 12 "
                "is the reduced campaign (L = 4 R, lc = 1), R = 25 the paper-size anchors (the paper's R and lc = 1.25, "
                "L = 5 R against its 10 R). \"SPEC §8\" is the project specification's list of traps in reading "
                "the paper's numbers; each is stated in the section \"Units and conventions\" below.", ""]
        table = ["| figure | what | paper | mpcflow | verdict |", "|---|---|---|---|---|"]
        table += ["| " + " | ".join(r) + " |" for r in self.summary_rows]
        self.lines[self.summary_at:self.summary_at] = head + table + [""]


def make_reproduction(inputs: Sequence[str], out: str = "docs") -> str:
    """Write ``out/reproduction.md`` and ``out/reproduction/*.png`` from the results under `inputs`.

    The figure folder is emptied first, so that it holds only what this report drew.
    Returns the path of the markdown file.
    """

    points = load_points(inputs)
    if not points:
        raise ParameterError(f"invalid input {', '.join(map(str, inputs))}: no campaign results (runs.csv) "
                             "found; run `mpcflow reproduce CAMPAIGN` first")
    fig_dir = os.path.join(out, FIG_DIR)
    if os.path.isdir(fig_dir):
        shutil.rmtree(fig_dir)
    rep = Reproduction(points, out, find_results(inputs))
    text = rep.build()
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, REPORT)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path
