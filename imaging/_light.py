"""The light falling across the photo, mapped from the beads' gains.

Vignetting and a lamp to one side make the light fall off across the photo;
across one bead that slope would pull the template fit toward the brighter
side. Each bead's fitted gain samples the light at its centre: a smooth
surface through them, in the photo's fractional coordinates
(``u = (x + 0.5) / W - 0.5``, ``v`` likewise: the same at any binning), is
divided out of the photo before the rounds that follow.
"""

import numpy as np
from numba import njit

__all__ = ["divide_light", "fit_light", "light_at"]

# Coefficients per degree of the surface, and back.
_DEGREE = {10: 3, 6: 2, 3: 1}


def _exponents(degree):
    # The surface's terms u^i v^j, in the order of its coefficients.
    return [(i, j) for i in range(degree + 1) for j in range(degree + 1 - i)]


def _surface(coef, u, v):
    return sum(c * u ** i * v ** j for c, (i, j) in zip(coef, _exponents(_DEGREE[len(coef)])))


def fit_light(x, y, gain, shape):
    """The light from the beads' gains, scaled to the median bead.

    The cubic first; where it runs wild away from the beads (the empty cell
    above a small bed: a wrong light distorts every bead it is divided out
    of), the quadratic (vignetting, a lamp's falloff), then the plane.
    Beads in odd surroundings (outliers of the fit) do not vote.

    Parameters
    ----------
    x, y : (N,) float ndarray, [px]
        Bead centres.
    gain : (N,) float ndarray
        Their fitted contrasts.
    shape : tuple of int
        ``(H, W)`` of the photo the centres are in.

    Returns
    -------
    coef : (10,), (6,) or (3,) float ndarray or None
        The surface's coefficients (None when no degree gives a sane light).
    """
    h, w = shape
    u, v = (x + 0.5) / w - 0.5, (y + 0.5) / h - 0.5
    for degree in (3, 2, 1):
        a = np.column_stack([u ** i * v ** j for i, j in _exponents(degree)])
        use = np.isfinite(gain) & (gain > 0)
        for _ in range(3):
            if use.sum() < 3 * a.shape[1]:
                break
            coef, *_ = np.linalg.lstsq(a[use], gain[use], rcond=None)
            resid = gain - a @ coef
            mad = np.median(np.abs(resid[use])) + 1e-12
            use &= np.abs(resid) < 4.0 * 1.4826 * mad
        else:
            coef = coef / np.median(gain[use])
            if _sane(coef, shape):
                return coef
    return None


def _sane(coef, shape):
    # No lamp puts less than a fifth of the median bead's light anywhere in
    # the photo: a surface that does ran wild. Checked on a grid of 16 px
    # cells (the surface is smooth).
    h, w = shape
    gh, gw = max(2, h // 16), max(2, w // 16)
    u, v = np.meshgrid((np.arange(gw) + 0.5) / gw - 0.5, (np.arange(gh) + 0.5) / gh - 0.5)
    field = _surface(coef, u, v)
    return bool(np.isfinite(field).all() and field.min() > 0.2)


def light_at(coef, x, y, shape):
    """The light at points ``(x, y)`` [px] of a photo of ``shape``."""
    h, w = shape
    return _surface(coef, (np.asarray(x) + 0.5) / w - 0.5, (np.asarray(y) + 0.5) / h - 0.5)


def divide_light(grey, coef):
    """The photo with the light divided out, as float32.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
    coef : ndarray
        From `fit_light` (at any binning of this photo).
    """
    grey = np.ascontiguousarray(grey, dtype=np.float32)
    # The surface as a cubic in u whose four coefficients are polynomials in
    # v: along[i, j] multiplies u^i v^j.
    along = np.zeros((4, 4))
    for c, (i, j) in zip(coef, _exponents(_DEGREE[len(coef)])):
        along[i, j] = c
    out = np.empty_like(grey)
    _divide(grey, along, out)
    return out


@njit(cache=True, error_model="numpy")
def _divide(grey, along, out):
    # Row by row: the cubic's coefficients at this row's v, then Horner in u
    # along the row. Fixed degree, float32 pixels, row views and numpy's
    # error model (no ZeroDivisionError check per pixel) let the loop
    # vectorise: 4x faster.
    h, w = grey.shape
    u = ((np.arange(w) + 0.5) / w - 0.5).astype(np.float32)
    a = np.empty(4, dtype=np.float32)
    for row in range(h):
        v = (row + 0.5) / h - 0.5
        for i in range(4):
            a[i] = along[i, 0] + v * (along[i, 1] + v * (along[i, 2] + v * along[i, 3]))
        a0, a1, a2, a3 = a[0], a[1], a[2], a[3]
        src = grey[row]
        dst = out[row]
        for col in range(w):
            x = u[col]
            dst[col] = src[col] / (a0 + x * (a1 + x * (a2 + x * a3)))
