"""The argument checks shared by the analysis modules: one function a kind of value, one message
form — ``invalid parameter NAME = VALUE: what would be valid`` — raised as
:class:`~mpcflow.errors.ParameterError` (a ValueError)."""

import math
import numbers

from .errors import ParameterError


def positive(name: str, value, allow_zero: bool = False) -> float:
    """``value`` as a float if it is a finite real number > 0 (>= 0 with ``allow_zero``)."""
    ok = not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(float(value))
    if ok:
        v = float(value)
        ok = v > 0 or (allow_zero and v == 0)
    if not ok:
        raise ParameterError(f"invalid parameter {name} = {value!r}: a finite number "
                             f"{'>= 0' if allow_zero else '> 0'}")
    return float(value)
