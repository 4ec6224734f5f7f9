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


def legend_below(ax, handles=None, grow: bool = True, **kw) -> None:
    """The legend under the axes, where it covers no data (nothing if the axes have no labels).
    `handles` (artists with labels) fixes the order, else the axes' own; with `grow` the figure
    grows by the legend's height (else the caller sizes it, e.g. once for several panels); `kw`
    goes to ``Axes.legend`` (fontsize 7 and no frame unless given)."""
    labels = [h.get_label() for h in handles] if handles is not None else ax.get_legend_handles_labels()[1]
    if not labels:
        return
    if grow:
        w, h = ax.figure.get_size_inches()
        ax.figure.set_size_inches(w, h + 0.17 * len(labels) + 0.2)
    kw.setdefault("fontsize", 7)
    kw.setdefault("frameon", False)
    if handles is not None:
        kw["handles"] = handles
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), **kw)
