"""A plot's y axis and the corner of its legend, from the envelope of its data.

The axis spans the data with a margin, and at least the plot's ``min_span`` (noise of
0.07 mm on a handle that holds still is not drawn as a large signal). The legend, a box
of about ``LEGEND_ROW_PX`` per entry and the longest name's width, goes to the first
corner (left top, right top, left bottom, right bottom) where no line runs under it. Where
every corner has data, the plot makes room for it where that squeezes the data less:
the y axis grows at the top until the legend's band above the data is free, or the time
axis runs on past the run's end until the legend fits right of the last tick (a legend
of many short names: the joints). A legend never covers data. Sizes are in the plot's
pixels, ``plot_px`` (the layout's share of a 1920 x 1080 window). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEGEND_ROW_PX = 22.5  # measured on rerun 0.41's renders at 1920 x 1080
LEGEND_PAD_PX = 10.0
LEGEND_CHAR_PX = 6.0
LEGEND_SWATCH_PX = 34.0
MARGIN = 0.06  # of the span, above and below the data
CORNERS = ("LeftTop", "RightTop", "LeftBottom", "RightBottom")


@dataclass(frozen=True)
class Frame:
    """A plot's y range, legend corner (one of :data:`CORNERS`) and the end of its time
    axis (None: the run's end)."""

    y_range: tuple[float, float]
    corner: str
    t_axis_end_s: float | None = None


def legend_size(names: list[str], plot_px: tuple[float, float]) -> tuple[float, float]:
    """The legend's width and height as fractions of the plot's."""
    w = LEGEND_SWATCH_PX + LEGEND_CHAR_PX * max((len(n) for n in names), default=0)
    h = LEGEND_PAD_PX + LEGEND_ROW_PX * len(names)
    return min(w / plot_px[0], 1.0), min(h / plot_px[1], 0.9)


def frame(
    t_s: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    t_end_s: float,
    *,
    names: list[str],
    plot_px: tuple[float, float],
    min_span: float = 0.0,
    fixed: tuple[float, float] | None = None,
    top_quantile: float | None = None,
) -> Frame | None:
    """The frame of a plot whose data lie, in the time bin starting at ``t_s[i]``,
    between ``lo[i]`` and ``hi[i]`` ((bins, series): every series of the plot; inf / -inf
    where a bin is empty). ``fixed``: the data's range as known beforehand (drawn whole);
    ``top_quantile``: the top of the axis at that quantile of the bins' maxima instead of
    their maximum (a lone outlier goes off the top). None without data."""
    lo, hi = np.asarray(lo, float).ravel(), np.asarray(hi, float).ravel()
    t = np.repeat(np.asarray(t_s, float), np.asarray(hi).size // max(len(t_s), 1))
    ok = np.isfinite(lo) & np.isfinite(hi) & (t <= t_end_s)
    if fixed is not None:
        y0, y1 = fixed
    elif not ok.any():
        return None
    else:
        y0 = float(lo[ok].min())
        y1 = float(np.quantile(hi[ok], top_quantile) if top_quantile else hi[ok].max())
        span, mid = max(y1 - y0, min_span, 1e-12), 0.5 * (y0 + y1)
        y0, y1 = mid - 0.5 * span, mid + 0.5 * span
        y0, y1 = y0 - MARGIN * span, y1 + MARGIN * span
    w, h = legend_size(names, plot_px)
    if not names:
        return Frame((y0, y1), "LeftTop")
    u = t[ok] / max(t_end_s, 1e-9)  # the time axis spans the run
    b_lo, b_hi = lo[ok], np.minimum(hi[ok], y1)

    def free(corner: str, top: float) -> bool:
        x_band = u <= w if corner.startswith("Left") else u >= 1.0 - w
        if corner.endswith("Top"):
            band_lo, band_hi = top - h * (top - y0), top
        else:
            band_lo, band_hi = y0, y0 + h * (top - y0)
        return not np.any(x_band & (b_hi >= band_lo) & (b_lo <= band_hi))

    for corner in CORNERS:
        if free(corner, y1):
            return Frame((y0, y1), corner)
    if w < h:  # the legend right of the run's end: the data keep (1 - w) of the width
        return Frame((y0, y1), "RightTop", t_axis_end_s=t_end_s / (1.0 - w) * 1.02)
    # the top band of height h (of the grown axis) must lie above the data: y1' with
    # y1' - h (y1' - y0) >= y1
    grown = y0 + (y1 - y0) / (1.0 - h) + 0.02 * (y1 - y0)
    return Frame((y0, grown), "RightTop")
