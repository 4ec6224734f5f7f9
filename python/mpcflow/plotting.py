"""matplotlib for the figures of `mpcflow report` and the reproduction report: an optional
dependency (``pip install "mpcflow[plot]"``), imported when a figure is drawn and set to the
file-only Agg backend."""

from .errors import ParameterError


def pyplot():
    """``matplotlib.pyplot`` with the Agg backend, or a ParameterError that says how to install it."""
    try:
        import matplotlib
    except ImportError:
        raise ParameterError("mpcflow report needs matplotlib: pip install \"mpcflow[plot]\"") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt
