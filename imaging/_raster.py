"""Compiled rasterisation kernels for `imaging.synthetic`.

Each kernel takes arrays and scalars only and writes into the buffer it is
given. Pixel centres sit at integer coordinates (DESIGN section 3), so pixel
``(col, row)`` covers ``[col - 0.5, col + 0.5) x [row - 0.5, row + 0.5)``.
"""

import math

from numba import njit

__all__ = ["disc_row", "paint_beads", "paint_coverage", "pixel_range", "STYLE_IDS"]

# Order matters: the kernel switches on these integers.
STYLE_IDS = {"front": 0, "back": 1, "ring": 2}


@njit(cache=True)
def pixel_range(lo, hi, n):
    """Indices of the pixels whose centres lie in ``[lo, hi]``, within ``0 .. n - 1``.

    Parameters
    ----------
    lo, hi : float, [px]
        The span along one axis.
    n : int
        Pixels along that axis.

    Returns
    -------
    first, last : int
        The first and last index (``last < first`` when none).
    """
    return max(0, int(math.ceil(lo))), min(n - 1, int(math.floor(hi)))


@njit(cache=True)
def disc_row(xc, dy, r, n):
    """Columns of one row whose pixel centres lie within ``r`` of a disc's centre.

    Parameters
    ----------
    xc : float, [px]
        The centre's column.
    dy : float, [px]
        The row's offset from the centre's row.
    r : float, [px]
        The disc's radius.
    n : int
        Pixels along the row.

    Returns
    -------
    first, last : int
        As `pixel_range` (``last < first`` when none).
    """
    half = math.sqrt(max(r * r - dy * dy, 0.0))
    return pixel_range(xc - half, xc + half, n)


@njit(cache=True)
def _shade(style, u, v, lx, ly, lz):
    # Radiance of a bead at normalised offset (u, v) from its centre
    # (u right, v down, u^2 + v^2 <= 1), before illumination and noise.
    rho2 = u * u + v * v
    nz = math.sqrt(max(0.0, 1.0 - rho2))
    if style == 0:
        # Matte alumina sphere lit by a lamp near the camera: Lambert term
        # with ambient fill (the limb stays above the background) and a
        # Blinn-Phong highlight toward the lamp.
        ndl = u * lx + v * ly + nz * lz
        diffuse = max(ndl, 0.0)
        hx, hy, hz = lx, ly, lz + 1.0
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        ndh = max((u * hx + v * hy + nz * hz) / hn, 0.0)
        return 0.80 * (0.30 + 0.70 * diffuse) + 0.45 * ndh ** 60
    if style == 1:
        # Back light through a translucent bead: dark disc, the bead acts as
        # a ball lens and focuses a bright spot at its centre.
        rho = math.sqrt(rho2)
        return 0.06 + 0.02 * rho + 0.55 * math.exp(-rho2 / (2.0 * 0.13 * 0.13))
    # Ring light around the lens: low contrast, the reflection of the ring is
    # a bright annulus, the limb darkens slightly.
    rho = math.sqrt(rho2)
    ring = math.exp(-(rho - 0.62) ** 2 / (2.0 * 0.07 * 0.07))
    return 0.50 - 0.07 * rho2 * rho2 + 0.18 * ring


@njit(cache=True)
def paint_beads(img, xs, ys, radius, albedo, order, style, lx, ly, lz, ss):
    """Composite opaque beads over ``img`` in the given depth order.

    Parameters
    ----------
    img : (H, W) float64 ndarray
        Canvas, modified in place (linear radiance).
    xs, ys : (N,) float64 ndarray, [px]
        Bead centres.
    radius : (N,) float64 ndarray, [px]
        Projected bead radii.
    albedo : (N,) float64 ndarray
        Brightness of each bead relative to the style's (beads differ a
        little in colour and surface).
    order : (N,) int64 ndarray
        Indices from the back plate to the front plate; later beads hide
        earlier ones where projections overlap.
    style : int
        One of `STYLE_IDS`.
    lx, ly, lz : float
        Unit vector toward the lamp (image x right, y down, z to camera).
    ss : int
        Supersampling factor per axis (anti-aliasing of the silhouette).
    """
    h, w = img.shape
    inv = 1.0 / (ss * ss)
    for k in range(order.shape[0]):
        i = order[k]
        r = radius[i]
        # A pixel reaches 0.5 px beyond its centre: 1 px of margin is ample.
        x0, x1 = pixel_range(xs[i] - r - 1.0, xs[i] + r + 1.0, w)
        y0, y1 = pixel_range(ys[i] - r - 1.0, ys[i] + r + 1.0, h)
        for row in range(y0, y1 + 1):
            for col in range(x0, x1 + 1):
                covered = 0
                radiance = 0.0
                for a in range(ss):
                    sy = row - 0.5 + (a + 0.5) / ss
                    v = (sy - ys[i]) / r
                    for b in range(ss):
                        sx = col - 0.5 + (b + 0.5) / ss
                        u = (sx - xs[i]) / r
                        if u * u + v * v <= 1.0:
                            covered += 1
                            radiance += albedo[i] * _shade(style, u, v, lx, ly, lz)
                if covered > 0:
                    img[row, col] = img[row, col] * (1.0 - covered * inv) + radiance * inv


@njit(cache=True)
def paint_coverage(img, xs, ys, radius, ss):
    """Add each disc's area coverage (0..1 per pixel, clipped at 1) to ``img``.

    Used for soft shadows and dust: the caller blurs the result.

    Parameters
    ----------
    img : (H, W) float64 ndarray
        Canvas, modified in place.
    xs, ys, radius : (N,) float64 ndarray, [px]
        Disc centres and radii.
    ss : int
        Supersampling factor per axis.
    """
    h, w = img.shape
    inv = 1.0 / (ss * ss)
    for i in range(xs.shape[0]):
        r = radius[i]
        # A pixel reaches 0.5 px beyond its centre: 1 px of margin is ample.
        x0, x1 = pixel_range(xs[i] - r - 1.0, xs[i] + r + 1.0, w)
        y0, y1 = pixel_range(ys[i] - r - 1.0, ys[i] + r + 1.0, h)
        for row in range(y0, y1 + 1):
            for col in range(x0, x1 + 1):
                covered = 0
                for a in range(ss):
                    dy = row - 0.5 + (a + 0.5) / ss - ys[i]
                    for b in range(ss):
                        dx = col - 0.5 + (b + 0.5) / ss - xs[i]
                        if dx * dx + dy * dy <= r * r:
                            covered += 1
                img[row, col] = min(1.0, img[row, col] + covered * inv)
