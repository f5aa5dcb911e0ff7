"""The measuring window and phi, from bead centres in millimetres.

One rule serves the detector and the synthetic ground truth, so a phi error
measured on a synthetic photo comes from the detection alone.
"""

import numpy as np

from acquisition import window_packing_fraction

__all__ = ["free_surface_mm", "measurement_window", "packing_fraction"]

# Width of the columns the free surface is sampled in, in bead diameters: wide
# enough that every column holds a bead at the top of the bed, narrow enough to
# follow a tilted or bumpy surface.
SURFACE_COLUMN_D = 2.0


def free_surface_mm(x_mm, y_mm, d_mm, x_lo_mm, x_hi_mm):
    """Height of the bed's free surface over ``[x_lo_mm, x_hi_mm]``.

    The span is cut into columns ``SURFACE_COLUMN_D`` bead diameters wide;
    each column's top is the top of its highest bead, and the free surface is
    the lowest of those tops, so a window below it lies inside the bed
    everywhere.

    Parameters
    ----------
    x_mm, y_mm : (N,) array_like of float, [mm]
        Bead centres, y up from the cell floor.
    d_mm : float, [mm]
        Nominal bead diameter.
    x_lo_mm, x_hi_mm : float, [mm]
        The horizontal span to sample.

    Returns
    -------
    height : float, [mm]
        The free surface above the floor; NaN when no bead lies in the span.
    """
    x = np.asarray(x_mm, dtype=float)
    top = np.asarray(y_mm, dtype=float) + 0.5 * d_mm
    n_columns = max(1, int(round((x_hi_mm - x_lo_mm) / (SURFACE_COLUMN_D * d_mm))))
    edges = np.linspace(x_lo_mm, x_hi_mm, n_columns + 1)
    column = np.searchsorted(edges, x, side="right") - 1
    inside = (column >= 0) & (column < n_columns)
    if not inside.any():
        return float("nan")
    tops = np.full(n_columns, -np.inf)
    np.maximum.at(tops, column[inside], top[inside])
    tops = tops[np.isfinite(tops)]
    return float(tops.min())


def measurement_window(x_mm, y_mm, d_mm, cell_width_mm, margin_mm):
    """The window ``margin_mm`` inside the walls, the floor and the free surface.

    Parameters
    ----------
    x_mm, y_mm : (N,) array_like of float, [mm]
        Bead centres, y up from the cell floor.
    d_mm : float, [mm]
        Nominal bead diameter.
    cell_width_mm : float, [mm]
        Distance between the cell's inner walls.
    margin_mm : float, [mm]
        Distance of the window from each border.

    Returns
    -------
    window : tuple of 4 float, [mm]
        ``(xmin, xmax, ymin, ymax)``.

    Raises
    ------
    ValueError
        If the bed is too shallow or the cell too narrow for the margin.
    """
    xmin, xmax = margin_mm, cell_width_mm - margin_mm
    surface = free_surface_mm(x_mm, y_mm, d_mm, xmin, xmax)
    ymin, ymax = margin_mm, surface - margin_mm
    if not (xmax > xmin and ymax > ymin):
        raise ValueError(
            f"no room for a window {margin_mm} mm inside a {cell_width_mm} mm cell "
            f"whose bed surface is at {surface:.2f} mm")
    return (float(xmin), float(xmax), float(ymin), float(ymax))


def packing_fraction(x_mm, y_mm, d_mm, window):
    """Packing fraction of d_mm discs in ``window`` (overlaps counted twice).

    Parameters
    ----------
    x_mm, y_mm : (N,) array_like of float, [mm]
        Bead centres.
    d_mm : float, [mm]
        Disc diameter every bead is counted with (the paper's d = 1 mm).
    window : tuple of 4 float, [mm]
        ``(xmin, xmax, ymin, ymax)``.

    Returns
    -------
    phi : float
        Dimensionless.
    """
    return window_packing_fraction(x_mm, y_mm, 0.5 * d_mm, *window)
