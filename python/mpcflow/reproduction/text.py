"""Numbers as text: digits set by their error, σ counts, p-values, verdict words."""

from __future__ import annotations

import math


def fmt_g(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def pm(mean: float, err: float) -> str:
    """mean ± err, the error to two significant digits and the mean to the same decimal place."""
    if not (math.isfinite(err) and err > 0 and math.isfinite(mean)):
        return f"{fmt_g(mean)} ± {fmt_g(err, 2)}"
    d = 1 - math.floor(math.log10(err))
    if d <= 0:
        return f"{round(mean, d):.0f} ± {round(err, d):.0f}"
    return f"{mean:.{d}f} ± {err:.{d}f}"


def p_text(p: float) -> str:
    return f"{p:.3f}" if p >= 0.001 else f"{p:.1e}"


def sigmas(z: float, signed: bool = True) -> str:
    """A σ count to one decimal (verdicts that turn on the 2 σ line say so in words)."""
    return f"{z:{'+' if signed else ''}.1f} σ"


#: the report's one rule: a difference of at least this many σ is resolved (agrees/disagrees at 2 σ)
Z_RESOLVED = 2.0


def resolved(d: float, error: float = 1.0) -> bool:
    """A difference `d` with standard error `error` is resolved: |d| >= Z_RESOLVED σ."""
    return abs(d) >= Z_RESOLVED * error


def agreement(z: float) -> str:
    """A verdict on a difference of z σ (the 2 σ rule; 1.5–2 σ named marginal)."""
    if resolved(z):
        return f"disagrees ({sigmas(z)})"
    return f"agrees within 2 σ ({sigmas(z)}{', marginal' if abs(z) >= 1.5 else ''})"


def telling_agreement(z: float, z_alternative: float, alternative: str) -> str:
    """A verdict on a measured exponent z σ from the paper's that agrees only where it also tells the
    paper's value from an ``alternative`` its claim excludes (at least 2 σ from it, z_alternative);
    else "consistent, but … cannot tell"."""
    if resolved(z) or resolved(z_alternative):
        return agreement(z)
    return f"consistent ({sigmas(z)}), but {alternative} is {abs(z_alternative):.1f} σ away too: cannot tell"


def sentence(clauses) -> str:
    """Clauses joined by "; ", the first letter capitalised (no full stop added)."""
    text = "; ".join(clauses)
    return text[:1].upper() + text[1:]
