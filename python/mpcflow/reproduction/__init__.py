"""The reproduction report: the paper's numbers beside mpcflow's, built from committed campaign results alone.

    mpcflow report results/ [--out docs/]

reads every campaign results folder under the inputs (a folder with a ``runs.csv``, written by
``mpcflow reproduce``, :mod:`mpcflow.campaign`) and writes ``OUT/reproduction.md`` with its figures
in ``OUT/reproduction/``. Nothing is simulated: every number comes from the ``runs.csv`` rows and
the series CSVs next to them, and the same results give the same text (the Boltzmann error sampling
uses a fixed seed; no dates are written).

How runs become numbers
-----------------------
Runs are grouped into points by their physical scene (kind, R, L, lc, Re, a/R, r/R, M g on the
sphere or not), whatever sweep or campaign they came from. For a quantity x of a point with N runs:

* the mean x̄ = (1/N) Σ x̂ᵢ;
* the **error of the mean** σ_x̄ = (Σ εᵢ²)^½ / N from the runs' own blocking errors εᵢ (every
  sample enters; the kind is written "σ_mean"); for a held sphere's lift and axial velocity εᵢ is
  the Jonsson blocking error of the run's committed series (:func:`mpcflow.campaign.run_error`);
* the paper's **eq. (11) spread** σ = [Σ (x̂ᵢ − x̄)² / (N − 1)]^½, the spread of single runs
  (written "σ eq. 11", N ≥ 2), and the χ² of the runs about their mean against their own errors,
  which says whether the blocking errors are honest. A point has N − 1 dof (one, for two runs), so
  χ² is summed over the pool of all points of one kind and size (:meth:`Point.pooled_chi2`); where
  the pool's χ²/dof is above 1, σ_x̄ of each of its points is scaled by √(χ²/dof).

Figures use σ_x̄ for error bars unless a label says otherwise. The CPU hours of a number are those
of the runs behind it (calibration of ν included).

Derived numbers
---------------
* r_eq: the first sign change of f_lift from + to − at r > 0, by linear interpolation between the
  two bracketing points, with f(0) = 0 exact by symmetry (the measured f(0) is the check of it);
  σ(r_eq) from drawing every lift of the curve from N(f, σ_x̄) (:func:`resampled_crossing`, which
  also gives the fraction of draws that cross at all), the first-order σ of the two points beside
  it. A curve without such a change is reported as "no off-axis zero" with the largest f/σ found.
* the exponent m of f ∝ (a/R)^m: weighted fit of log f against log(a/R) at each r/R ≤ 0.2 that has
  a positive lift at two sizes or more (:func:`mpcflow.stats.fit_power_law`).
* v̄_z/u(r): u(r) = A − B r² from the parabola fits of the Poiseuille runs of the same channel and Re
  (slip included), not the design formula; the lag exponent from 1 − v̄_z(0)/u_max against a/R.
* Boltzmann P(r): U(r) = −∫ f, P ∝ exp(−U/kBT), kBT = 1, linear interpolation (the paper's choice)
  of the lift with f(0) = 0,
  errors by sampling the lift table (:func:`mpcflow.boltzmann.boltzmann_uncertainty`); r_max, b.
* free runs: the weighted KDE P(r) of the pooled r series (:func:`mpcflow.kde.radial_kde`); r_max, b
  per run and their spread; the L1 distance to the Boltzmann P(r) with its block-bootstrap error
  and the distances that noise alone and no focusing give in model runs as long and as correlated
  as the free runs (:func:`mpcflow.boltzmann.compare_with_samples`).
"""

from .build import Reproduction, make_reproduction
from .document import FIG_DIR, REPORT
from .results import Point, find_results, is_results_input, resampled_crossing, zero_crossing
from .text import pm, sigmas

__all__ = ["FIG_DIR", "REPORT", "Point", "Reproduction", "find_results", "is_results_input", "make_reproduction",
           "pm", "resampled_crossing", "sigmas", "zero_crossing"]
