"""The report being written: its state (points, curves, flows, the rows of the cost table) and
the helpers every section writes with (text lines, tables, figures)."""

from __future__ import annotations

import os
from typing import List, Optional, Sequence, Tuple

from ..plotting import pyplot
from .results import Flow, Key, Point, curves, flows


FIG_DIR = "reproduction"
REPORT = "reproduction.md"


class Document:
    """The state every section reads (points, curves, flows; the results folders they came from)
    and writes (text lines, figures, cost rows, the Boltzmann results of Fig. 12)."""

    def __init__(self, points: List[Point], out: str, results_dirs: Sequence[str] = ()):
        self.points = points
        self.results_dirs = list(results_dirs)
        self.out = out
        self.fig_dir = os.path.join(out, FIG_DIR)
        self.lines: List[str] = []
        self.figures: List[str] = []
        self.cost_rows: List[Tuple[str, float]] = []
        #: verdicts still open and what settling them would cost (the sections' estimates)
        self.open_costs: List[Tuple[str, float, str]] = []
        #: one row per verdict for the summary at the top: figure, what, paper, here, verdict
        self.summary_rows: List[List[str]] = []
        self.summary_at = 0     # the line the summary is inserted at (after the header's opening)
        self.flows = flows(points)
        self.curves = curves(points)
        self.free = [p for p in points if p.key.kind == "free"]

    def w(self, text: str = ""):
        self.lines.append(text)

    def summarize(self, figure: str, what: str, paper: str, here: str, verdict: str):
        """A verdict for the summary table (the sections' text gives its basis)."""
        self.summary_rows.append([figure, what, paper, here, verdict])

    def table(self, head: Sequence[str], rows: Sequence[Sequence[str]]):
        self.w("| " + " | ".join(head) + " |")
        self.w("|" + "|".join("---" for _ in head) + "|")
        for r in rows:
            self.w("| " + " | ".join(str(x) for x in r) + " |")
        self.w()

    def save(self, fig, name: str, caption: str):
        os.makedirs(self.fig_dir, exist_ok=True)
        path = os.path.join(self.fig_dir, name + ".png")
        fig.savefig(path, dpi=110, bbox_inches="tight", metadata={"Software": None})
        self.plt().close(fig)
        self.figures.append(name + ".png")
        self.w(f"![{caption}]({FIG_DIR}/{name}.png)")
        self.w()

    @staticmethod
    def plt():
        return pyplot()

    def reference_size(self) -> str:
        """The size with the most lift curves (the reduced campaign's): figures name only other sizes."""
        sizes = [c.key.size() for c in self.curves]
        return max(set(sizes), key=sizes.count) if sizes else ""

    def curve_style(self, key: Key) -> Tuple[str, str]:
        """(colour, line style) of a lift curve in every figure: the colour by a/R; dashed force-free,
        solid with M g, dotted at Re below 20, dash-dotted at another size than the reference."""
        sizes = sorted({c.key.a for c in self.curves} | {key.a})
        colour = f"C{sizes.index(key.a) % 10}"
        style = (":" if key.re < 20 else "-" if key.mg else "--" if key.size() == self.reference_size() else "-.")
        return colour, style

    def curve_label(self, key: Key) -> str:
        """The legend text of a curve: its Re, a/R and force, and its size where not the reference."""
        return (f"Re = {key.re:g}, a/R = {key.a:g}, {key.force()}"
                + ("" if key.size() == self.reference_size() else f", {key.size()}"))

    def flow_for(self, key: Key) -> Optional[Flow]:
        return self.flows.get(key.channel())
