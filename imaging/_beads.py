"""Bead centres with subpixel accuracy.

Two stages:

1. Candidates on a copy downsampled to ~12 px per bead: the coherence of
   the radial gradient on a ring of the bead radius with a centred circle
   (the silhouette, whatever the shading inside it, and whatever the
   contrast), a peak per bead; the sign of the dominant peaks tells bright
   beads on dark from dark on bright.
2. Refinement at full resolution against the photo's own mean bead: an
   empirical template stacked from all beads on a grid 4x finer than the
   pixels (each bead lands at a different subpixel phase, so the stack fills
   the fine grid and no interpolation kernel imprints the pixel grid), then a
   Gauss-Newton fit per bead of position, gain and offset. Each bead uses
   only the pixels nearer its centre than any neighbour's and outside every
   neighbour's (blurred) disc (`_spans`), so touching and overlapping
   neighbours do not pull it. After the first round the light falling
   across the photo (vignetting, a lamp to one side) is mapped from the
   beads' gains and divided out (`_light`), so its slope across a bead does
   not pull the fit either.

The template's own centre is anchored on the bead, not on the pixels the
candidates happened to start from: a bead that looks the same from opposite
sides (back light, ring light) is centred on its point of symmetry; a lit one
(front lamp: highlight and dark limb on opposite sides) on its silhouette,
read on 120 rays by fitting the blurred image of a step with a sloping inside
so that the shading moves the slope, not the edge.
"""

import functools
import math

import cv2
import numpy as np
from numba import njit
from scipy import fft, signal, special

from ._light import divide_light, fit_light, light_at
from ._spans import owned_spans

__all__ = ["CANDIDATE_SIGMA", "find_candidates", "refine_centres", "suppress_close"]

# Fine template grid: samples per pixel along each axis.
OVERSAMPLE = 4
# Template and fit footprint, in bead radii: beyond the silhouette by enough
# to see the edge through the blur.
FOOTPRINT_R = 1.3
# A mean bead whose two halves differ by less than this (rms, relative to its
# contrast) counts as point-symmetric: noise and JPEG leave ~0.02, a lamp to
# one side 0.3-0.5.
SYMMETRIC_BELOW = 0.05
# A ring response this many times its noise level is a clear bead candidate.
CANDIDATE_SIGMA = 3.0
# Closest two candidates may lie, [d]: one per bead (two touching beads are
# 1 d apart).
BEAD_SEPARATION_D = 0.6
# The same where a crystal's beads are looked for, [d]: below the 0.58 d
# between a crystal's interstice and the three beads around it, which under
# back light rings as they do (at 0.45 d every bead of a back-lit
# crystalline bed that lost 56 of its 900 beads has a peak within 0.15 d, at
# 0.6 d 28 of those 56 have none).
CRYSTAL_SEPARATION_D = 0.45


def find_candidates(grey, d_px, bounds, polarity=None, judge=None, px_per_bead=12,
                    separation_d=BEAD_SEPARATION_D):
    """Candidate bead centres, to about 0.05 d, down to the noise.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
        The photo.
    d_px : float, [px]
        Expected bead diameter.
    bounds : tuple of 4 float, [px]
        ``(left, right, top, bottom)`` region beads may lie in (the cell's
        interior).
    polarity : {1, -1} or None
        The beads' contrast if already known (judged where the beads are);
        decided from the peaks in ``judge`` when None.
    judge : tuple of 4 float or None, [px]
        The region whose peaks decide the polarity, within ``bounds``
        (``bounds`` itself when None).
    px_per_bead : int, [px]
        Beads larger than this are filtered on a copy shrunk by whole
        blocks to about this many px across (12: candidates to ~0.05 d).
    separation_d : float, [d]
        Closest two candidates may lie, the weaker dropped: 0.6 d keeps one
        per bead (two touching beads are 1 d apart); less keeps peaks a
        stronger one hides, such as the beads around a crystal's interstice
        (0.58 d from each) where it rings more strongly than they do.

    Returns
    -------
    x, y : (N,) float ndarray, [px]
        Candidate centres.
    strength : (N,) float ndarray
        Coherence of the gradient with a bead-sized circle (1 = perfect).
    significance : (N,) float ndarray
        The same in units of its noise level (pure noise gives ~1): each
        peak with a positive response, so a caller can take the clear ones
        (`CANDIDATE_SIGMA`) first and the faint ones where beads are missing.
    polarity : int
        +1 for beads darker than their surroundings, -1 for brighter.
    """
    f = max(1, int(d_px // px_per_bead))
    r = 0.5 * d_px / f
    half = int(math.ceil(r + 3))
    # Only the cell's interior and the filters' reach around it (blur, Sobel
    # and ring together reach half + 6 px of the small copy) are filtered:
    # peaks are taken inside bounds. The crop is made of whole f x f blocks
    # so INTER_AREA averages exact blocks (any other ratio would stretch the
    # grid and shift every candidate).
    left, right, top, bottom = bounds
    reach = (half + 8) * f
    c0 = max(0, int(left - reach) // f)
    r0 = max(0, int(top - reach) // f)
    c1 = min(grey.shape[1] // f, int(right + reach) // f + 1)
    r1 = min(grey.shape[0] // f, int(bottom + reach) // f + 1)
    crop = grey[r0 * f:r1 * f, c0 * f:c1 * f]
    small = crop if f == 1 else cv2.resize(crop, (c1 - c0, r1 - r0), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), 1.0)
    # The Sobel sums scaled by 1/8 (a power of two: exact).
    gx = cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(small, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    # The kernels keyed by r to 0.01 px (`_ring_kernels`).
    r_key = round(r, 2)
    ring, _ = _ring_kernels(r_key, half)
    response = _ring_filter(small, r_key, half, radial=True)
    # Normalised by the gradient energy on the same ring (Cauchy-Schwarz:
    # |response| <= sqrt(sum w * sum w |g|^2)), the response becomes the
    # coherence of the gradient with a centred circle, in [-1, 1]: a dim bead
    # scores as a bright one does, pixel noise ~1/sqrt(ring pixels). In
    # place, in float32: each temporary of the whole copy costs as much as a
    # filter's own arithmetic, and the peaks' dilation and erosion of a
    # float64 copy three times as much.
    np.multiply(gx, gx, out=gx)
    gx += np.multiply(gy, gy, out=gy)
    energy = _ring_filter(gx, r_key, half, radial=False)
    np.maximum(energy, 1e-20, out=energy)
    energy *= np.float32(ring.sum())
    coherence = np.divide(response, np.sqrt(energy, out=energy), out=energy)
    size = max(3, int(0.5 * d_px / f) | 1)
    footprint = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    # Peaks are taken at the copy's pixels inside bounds, a rectangle.
    inside = tuple(slice(int(min(max(math.ceil(lo / f) - origin, 0), n)),
                         int(min(max(math.floor(hi / f) - origin + 1, 0), n)))
                   for lo, hi, origin, n in ((bounds[2], bounds[3], r0, r1 - r0),
                                             (bounds[0], bounds[1], c0, c1 - c0)))
    # Pure noise gives a coherence of ~1/sqrt(ring pixels) (~0.1 at 12 px
    # per bead).
    noise = 1.0 / math.sqrt(np.count_nonzero(ring > 0.1))
    # The beads' contrast is the sign whose clear peaks add up to the larger
    # coherence: beads outnumber the gaps and vacancies of the other sign
    # and ring more coherently (on the benchmark photos and beds full of
    # vacancies the beads' sum is 1.4-3x the other's). Neither the sign of
    # the strongest peaks (under back light a crystalline bed's bright
    # vacancies ring as strongly as the beads) nor the count of clear peaks
    # (a disordered bed has as many bright gaps as beads) tells them apart.
    clear = CANDIDATE_SIGMA * noise
    found = {}
    for sign, extreme in ((1, cv2.dilate), (-1, cv2.erode)):
        if polarity in (None, sign):
            mask = np.zeros(coherence.shape, dtype=bool)
            mask[inside] = coherence[inside] == extreme(coherence, footprint)[inside]
            found[sign] = _peaks(coherence, mask, sign, (r0, c0), f, separation_d * d_px)
    if polarity is None:
        # Judged on one peak per bead: peaks kept closer are thinned first.
        judged = found
        if separation_d < BEAD_SEPARATION_D:
            judged = {}
            for sign, (px, py, values) in found.items():
                one = one_per_bead(px, py, d_px)
                judged[sign] = px[one], py[one], values[one]
        jl, jr, jt, jb = bounds if judge is None else judge
        totals = {sign: v[(v > clear) & (px >= jl) & (px <= jr) & (py >= jt) & (py <= jb)].sum()
                  for sign, (px, py, v) in judged.items()}
        polarity = 1 if totals[1] >= totals[-1] else -1
    x, y, values = found[polarity]
    return x, y, values, values / noise, polarity


@functools.lru_cache(maxsize=16)
def _ring_kernels(r, half):
    # The ring of radius 0.9 r [px of the small copy] the candidates are
    # read on, and the radial gradient on it: sum of gx * kx / rho + gy * ky
    # / rho over the ring, with the Sobel filters folded into the ring's
    # kernel so that it is one filter of the blurred copy. The same for
    # every photo of a series (r rounded to 0.01 px by the caller: a ring
    # 0.005 px off moves no candidate). r is made a numpy float64 for every
    # caller: arithmetic with a Python float stays in the float32 of the grid,
    # and a cache that holds 13.0 for np.float64(13.0) (equal keys) would let
    # whichever came first decide the kernels, and so every later photo's
    # centres in their last bits.
    r = np.float64(r)
    ky, kx = np.mgrid[-half:half + 1, -half:half + 1].astype(np.float32)
    rho = np.hypot(kx, ky)
    ring = np.exp(-0.5 * (rho - 0.9 * r) ** 2 / max(1.0, 0.15 * r) ** 2)
    rho[half, half] = 1.0
    sobel = np.array([[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]]) / 8.0
    radial = (signal.convolve2d(sobel, ring * kx / rho) + signal.convolve2d(sobel.T, ring * ky / rho))
    ring.flags.writeable = False
    radial = radial.astype(np.float32)
    radial.flags.writeable = False
    return ring, radial


# FFT sizes of the ring filters are whole multiples of this, [px of the copy];
# the kernels' spectra are kept for copies of at least KEPT_SPECTRUM_PX.
FFT_BLOCK = 32
KEPT_SPECTRUM_PX = 128 * 128


def _ring_filter(image, r, half, radial):
    # cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REPLICATE) for
    # the ring's radial kernel or the ring itself (`_ring_kernels`), by a
    # real FFT of the copy padded by replication against the kernel's
    # spectrum, which a series' photos share: 2.6 ms instead of 6.0 for a
    # whole rig photo's 0.33 MPix copy, no slower for a tile of 60 px. The
    # same to float32 rounding (8e-7 of the largest response).
    kernel = _ring_kernels(r, half)[1 if radial else 0]
    ph, pw = kernel.shape[0] // 2, kernel.shape[1] // 2
    padded = cv2.copyMakeBorder(image, ph, ph, pw, pw, cv2.BORDER_REPLICATE)
    # Sizes rounded up to whole FFT_BLOCKs: the photos of a run, whose beds
    # differ in height by a few rows of the copy, share the spectra (each
    # costs an FFT of its own: taken in turn, 15 rig and plain photos whose
    # every cell had spectra of its own took 10-25% longer each). Small
    # tiles' are not kept.
    shape = tuple(fft.next_fast_len(-(-n // FFT_BLOCK) * FFT_BLOCK, real=True)
                  for n in padded.shape)
    spectrum = fft.rfft2(padded, s=shape, workers=1)
    kept = padded.size >= KEPT_SPECTRUM_PX
    spectrum *= (_kernel_spectrum if kept else _kernel_spectrum.__wrapped__)(r, half, radial,
                                                                            shape)
    return fft.irfft2(spectrum, s=shape, workers=1)[ph:ph + image.shape[0],
                                                    pw:pw + image.shape[1]]


@functools.lru_cache(maxsize=32)
def _kernel_spectrum(r, half, radial, shape):
    # The spectrum that correlates with a `_ring_kernels` kernel: the kernel
    # flipped, its centre at the origin (wrapped), single precision.
    kernel = _ring_kernels(r, half)[1 if radial else 0]
    kh, kw = kernel.shape
    grid = np.zeros(shape, dtype=np.float32)
    grid[:kh, :kw] = kernel[::-1, ::-1]
    spectrum = fft.rfft2(np.roll(grid, (-(kh // 2), -(kw // 2)), axis=(0, 1)), workers=1)
    spectrum.flags.writeable = False
    return spectrum


def _peaks(coherence, mask, sign, origin, f, min_dist):
    # The peaks of sign * coherence at the pixels of mask, one per
    # min_dist-sized neighbourhood [px of the photo], strongest first, so a
    # faint peak never suppresses a clear one: the clear ones kept are those
    # a search for clear ones alone would keep. Subpixel by a parabola
    # through the neighbours (good enough as a start; the template fit does
    # the real work), then mapped to the photo: coherence is a copy binned
    # f x f whose pixel (0, 0) is the photo's block origin = (row, col).
    py, px = np.nonzero(mask)
    values = sign * coherence[py, px]
    keep = values > 0.0
    py, px, values = py[keep], px[keep], values[keep]
    h, w = coherence.shape
    pyc = np.clip(py, 1, h - 2)
    pxc = np.clip(px, 1, w - 2)
    centre = coherence[pyc, pxc]
    dx = _parabola(sign * coherence[pyc, pxc - 1], sign * centre, sign * coherence[pyc, pxc + 1])
    dy = _parabola(sign * coherence[pyc - 1, pxc], sign * centre, sign * coherence[pyc + 1, pxc])
    x = (origin[1] + pxc + dx + 0.5) * f - 0.5
    y = (origin[0] + pyc + dy + 0.5) * f - 0.5
    order = np.argsort(-values, kind="stable")
    idx = order[suppress_close(x[order], y[order], min_dist)]
    return x[idx], y[idx], values[idx]


# A spot more threefold than this (`threefold`) is taken for a crystal's
# interstice, not a bead's centre, where the beads are dark: on 32 back-lit
# rig photos (seeds 0, 5, 11 and 13; 26 and 48 px per bead; clean, JPEG 60,
# bead sd 1% and all effects) 11 of the 28 794 beads' spots scored more
# (99% of each photo's under 0.05-0.28, the most 0.43), and 73-99% of the
# spots 0.45-0.7 d from every bead did (medians 0.38-0.76); the first
# renderer's back-lit beads, flat inside, 0.21 at most (26, 48 and 88 px
# per bead). A bead whose spot is dropped is a hole the hole search fills.
THREEFOLD_MAX = 0.3
# The pixel noise's share of the floor under `threefold`'s amplitudes: a
# circle's Fourier amplitudes of pure noise are ~0.18 sigma each, and a
# flat bead interior's would score ~1/3 without it.
THREEFOLD_NOISE = 6.0


def pixel_noise(grey):
    """The photo's pixel noise sigma, from the differences of neighbouring pixels.

    Parameters
    ----------
    grey : (H, W) float ndarray

    Returns
    -------
    float
        1.4826 times the median absolute difference along rows, over
        sqrt(2), on every 32nd row (~1e5 differences in a 12-megapixel
        photo): the beads' edges, a minority of the pixels, do not move the
        median much.
    """
    return float(1.4826 * np.median(np.abs(np.diff(grey[::32], axis=1))) / math.sqrt(2.0))


def threefold(grey, x, y, d_px, noise):
    """How threefold the grey is on a circle of 0.2 d about each spot.

    Within a bead's silhouette the grey is rotationally symmetric, or
    one-sided where a lamp or a back light's parallax moves its highlight
    or spot; about a crystal's interstice it is threefold, its three cusps
    bright between three beads' rims.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
    x, y : (N,) ndarray, [px]
        Spots.
    d_px : float, [px]
        Bead diameter.
    noise : float
        The pixel noise sigma, in grey's units (`pixel_noise`).

    Returns
    -------
    (N,) float ndarray
        The m = 3 Fourier amplitude of the grey round the circle (24
        samples) over the sum of the m = 1, 2 and 3 ones and
        `THREEFOLD_NOISE` noise sigmas over sqrt(24), in [0, 1).
    """
    turn = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
    r = 0.2 * d_px
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ring = np.empty((x.size, turn.size))
    # cv2.remap, a tenth of scipy's map_coordinates' time, takes maps of
    # fewer than 2^15 rows: the spots in chunks.
    chunk = 2 ** 14
    for i in range(0, x.size, chunk):
        ring[i:i + chunk] = cv2.remap(
            grey, (x[i:i + chunk, None] + r * np.cos(turn)).astype(np.float32),
            (y[i:i + chunk, None] + r * np.sin(turn)).astype(np.float32), cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE)
    a1, a2, a3 = (np.abs(ring @ np.exp(-1j * m * turn)) / turn.size for m in (1, 2, 3))
    return a3 / (a1 + a2 + a3 + THREEFOLD_NOISE * noise / math.sqrt(turn.size) + 1e-12)


# How far from a spot, [d], `threefold_near` looks for an interstice's
# centre, and on how fine a grid: a match the template fit left on an
# interstice lies up to ~0.07 d off its centre (two on a back-lit 26 px
# photo), where the share has fallen from 0.43 to 0.23; 0.025 d apart, the
# grid comes within 0.018 d of it (0.35 and more). Within 0.1 d of the true
# centres of 43 200 beads on back-lit rig photos (seeds 0, 5, 7, 11, 13 and
# 23 at 26 and 48 px per bead; clean, JPEG 60, all effects, sd 1%) it is
# over THREEFOLD_MAX for 95, up to 0.54, 91 of them through JPEG 60.
THREEFOLD_REACH_D = 0.1
THREEFOLD_STEPS = 9


def threefold_near(grey, x, y, d_px, noise):
    """The largest `threefold` share within `THREEFOLD_REACH_D` of each spot.

    A fitted centre need not sit where an interstice's share peaks: the
    share falls off within a few hundredths of d of its centre.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
    x, y : (N,) ndarray, [px]
    d_px : float, [px]
    noise : float
        The pixel noise sigma (`pixel_noise`).

    Returns
    -------
    (N,) float ndarray
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    offsets = np.linspace(-THREEFOLD_REACH_D, THREEFOLD_REACH_D, THREEFOLD_STEPS) * d_px
    ox, oy = (v.ravel() for v in np.meshgrid(offsets, offsets))
    shares = threefold(grey, (x[:, None] + ox[None, :]).ravel(),
                       (y[:, None] + oy[None, :]).ravel(), d_px, noise)
    return shares.reshape(x.size, ox.size).max(axis=1)


def one_per_bead(x, y, d_px):
    """Which candidates, strongest first, lie `BEAD_SEPARATION_D` apart.

    Parameters
    ----------
    x, y : (N,) ndarray, [px]
        Candidates, strongest first (as `find_candidates` returns them).
    d_px : float, [px]
        Bead diameter.

    Returns
    -------
    keep : (N,) bool ndarray
        Those a search at `BEAD_SEPARATION_D` keeps, nearly: one that a
        closer search dropped beside a stronger one is not brought back
        where this drops that one too.
    """
    return suppress_close(x, y, BEAD_SEPARATION_D * d_px)


def _parabola(a, b, c):
    denom = a - 2.0 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(denom < 0, 0.5 * (a - c) / denom, 0.0)
    return np.clip(off, -0.5, 0.5)


def suppress_close(x, y, min_dist):
    """Greedy non-maximum suppression of points closer than ``min_dist``.

    Parameters
    ----------
    x, y : (N,) float ndarray, [px]
        Points, strongest first.
    min_dist : float, [px]
        A point within this distance of a stronger one kept is dropped.

    Returns
    -------
    keep : (N,) bool ndarray
    """
    keep = np.zeros(len(x), dtype=bool)
    if len(x):
        _suppress(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64),
                  float(min_dist), keep)
    return keep


@njit(cache=True)
def _suppress(x, y, r, keep):
    # Points in order; each is kept unless a point kept before lies within
    # r. The kept points are filed in cells of side r (a linked list per
    # cell), so each point looks at the kept points of its 3 x 3 cells only.
    n = x.shape[0]
    x0, y0 = x.min(), y.min()
    nx = int((x.max() - x0) / r) + 1
    ny = int((y.max() - y0) / r) + 1
    head = np.full(nx * ny, -1, dtype=np.int64)
    following = np.empty(n, dtype=np.int64)
    r2 = r * r
    for i in range(n):
        cx = int((x[i] - x0) / r)
        cy = int((y[i] - y0) / r)
        free = True
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                j = head[gy * nx + gx]
                while j >= 0 and free:
                    dx = x[j] - x[i]
                    dy = y[j] - y[i]
                    free = dx * dx + dy * dy > r2
                    j = following[j]
        keep[i] = free
        if free:
            following[i] = head[cy * nx + cx]
            head[cy * nx + cx] = i


@njit(cache=True)
def _stack_template(img, xs, ys, gain, offset, member, start, rows, first, last, o, acc, cnt):
    # Accumulate every owned pixel (runs start[i] .. start[i + 1] - 1) of
    # every member bead, normalised by the bead's gain and offset, into the
    # nearest cell of the fine grid (o, an integer, cells per px: pixel col
    # lands in cell col o + a bead's own offset).
    c = (acc.shape[0] - 1) // 2
    step = int(o)
    for i in range(xs.shape[0]):
        if not member[i]:
            continue
        bx = int(math.floor(0.5 - xs[i] * o)) + c
        by = int(math.floor(0.5 - ys[i] * o)) + c
        scale = 1.0 / gain[i]
        for k in range(start[i], start[i + 1]):
            row = rows[k]
            fy = row * step + by
            for col in range(first[k], last[k] + 1):
                fx = col * step + bx
                acc[fy, fx] += (img[row, col] - offset[i]) * scale
                cnt[fy, fx] += 1.0


@njit(cache=True)
def _bilinear(t, y, x):
    # t linearly interpolated at (y, x) (fine-grid cells), 0 outside t.
    # Plain comparisons and clamps: written as a chained comparison and
    # min(), the same test compiled 4x slower.
    h, w = t.shape
    if y < 0.0 or y > h - 1 or x < 0.0 or x > w - 1:
        return 0.0
    iy = int(y)
    if iy > h - 2:
        iy = h - 2
    ix = int(x)
    if ix > w - 2:
        ix = w - 2
    ay = y - iy
    ax = x - ix
    return ((1.0 - ay) * ((1.0 - ax) * t[iy, ix] + ax * t[iy, ix + 1])
            + ay * ((1.0 - ax) * t[iy + 1, ix] + ax * t[iy + 1, ix + 1]))


@njit(cache=True)
def _bilinear_flat(t, qy, qx, out):
    # out[k] = t at (qy[k], qx[k]): scipy's map_coordinates(order=1) at a
    # tenth of its cost.
    for k in range(qy.shape[0]):
        out[k] = _bilinear(t, qy[k], qx[k])


@njit(cache=True)
def _asymmetry(t, c, o, uy, ux, sy, sx, out):
    # out[k] = mean over the points u of (T(s_k + u) - T(s_k - u))^2, T the
    # template t (o cells per px, nominal centre at cell c), u and s in px.
    for k in range(sy.shape[0]):
        total = 0.0
        for j in range(uy.shape[0]):
            d = (_bilinear(t, c + o * (sy[k] + uy[j]), c + o * (sx[k] + ux[j]))
                 - _bilinear(t, c + o * (sy[k] - uy[j]), c + o * (sx[k] - ux[j])))
            total += d * d
        out[k] = total / uy.shape[0]


def _sample(t, qy, qx):
    # The template at fine-grid coordinates (qy, qx), any broadcastable shapes.
    qy, qx = np.broadcast_arrays(np.asarray(qy, dtype=np.float64), np.asarray(qx, dtype=np.float64))
    out = np.empty(qy.size)
    _bilinear_flat(np.ascontiguousarray(t, dtype=np.float64), np.ascontiguousarray(qy).ravel(),
                   np.ascontiguousarray(qx).ravel(), out)
    return out.reshape(qy.shape)


@njit(cache=True)
def _solve4(a, b, out):
    # Gaussian elimination with partial pivoting of the 4x4 system a x = b,
    # in place (a and b are per-call work buffers). False when singular.
    n = 4
    for k in range(n):
        p = k
        for r in range(k + 1, n):
            if abs(a[r, k]) > abs(a[p, k]):
                p = r
        if abs(a[p, k]) < 1e-30:
            return False
        if p != k:
            for c in range(n):
                a[k, c], a[p, c] = a[p, c], a[k, c]
            b[k], b[p] = b[p], b[k]
        for r in range(k + 1, n):
            f = a[r, k] / a[k, k]
            for c in range(k, n):
                a[r, c] -= f * a[k, c]
            b[r] -= f * b[k]
    for k in range(n - 1, -1, -1):
        s = b[k]
        for c in range(k + 1, n):
            s -= a[k, c] * out[c]
        out[k] = s / a[k, k]
    return True


@njit(cache=True, fastmath={"reassoc", "contract"})
def _fit_beads(img, xs, ys, gain, offset, start, rows, first, last, tpl, cy, cx, o, iters,
               max_step, tol, quality):
    # Gauss-Newton on (x, y, gain, offset) of each bead against the template,
    # over the pixels it owns (runs start[i] .. start[i + 1] - 1) where the
    # template has a gradient (listed once per bead: the step of a round is
    # far below the mask's 1 px margin). A bead's centre is the template's
    # point (cy, cx) [cells].
    # Updates xs, ys, gain, offset and quality in place; stops a bead once
    # its step is below tol [px]. The template has o (an integer) cells per
    # px, so all pixels of a bead sample it at one fractional phase: the
    # bilinear weights are computed once per bead and step, and each pixel
    # only adds its own whole-cell offset.
    n = tpl.shape[0]
    step_cells = int(o)
    n_max = 1
    for i in range(xs.shape[0]):
        owned = 0
        for k in range(start[i], start[i + 1]):
            owned += last[k] - first[k] + 1
        n_max = max(n_max, owned)
    cell_y = np.empty(n_max, dtype=np.int64)
    cell_x = np.empty(n_max, dtype=np.int64)
    vals = np.empty(n_max)
    a = np.empty((4, 4))
    b = np.empty(4)
    step = np.empty(4)
    for i in range(xs.shape[0]):
        npx = 0
        for k in range(start[i], start[i + 1]):
            row = rows[k]
            iy = int((row - ys[i]) * o + cy)
            for col in range(first[k], last[k] + 1):
                ix = int((col - xs[i]) * o + cx)
                if ix < 0 or iy < 0 or ix >= n or iy >= n:
                    continue
                if tpl[iy, ix, 3] == 0.0:
                    continue
                cell_y[npx] = row * step_cells
                cell_x[npx] = col * step_cells
                vals[npx] = img[row, col]
                npx += 1
        if npx < 8:
            quality[i] = 0.0
            continue
        for it in range(iters):
            a00 = a01 = a02 = a03 = a11 = a12 = a13 = a22 = a23 = a33 = 0.0
            b0 = b1 = b2 = b3 = 0.0
            ssr = 0.0
            sum_i = 0.0
            sum_i2 = 0.0
            xi = xs[i]
            yi = ys[i]
            gi = gain[i]
            oi = offset[i]
            # Pixel (row, col) samples the template at cell (row o + by + fy,
            # col o + bx + fx), fx and fy in [0, 1).
            qx = cx - xi * o
            qy = cy - yi * o
            bx = int(math.floor(qx))
            by = int(math.floor(qy))
            fx = qx - bx
            fy = qy - by
            w00 = (1.0 - fx) * (1.0 - fy)
            w01 = fx * (1.0 - fy)
            w10 = (1.0 - fx) * fy
            w11 = fx * fy
            for k in range(npx):
                ty = cell_y[k] + by
                tx = cell_x[k] + bx
                if tx < 0 or ty < 0 or tx >= n - 1 or ty >= n - 1:
                    continue
                v = (w00 * tpl[ty, tx, 0] + w01 * tpl[ty, tx + 1, 0]
                     + w10 * tpl[ty + 1, tx, 0] + w11 * tpl[ty + 1, tx + 1, 0])
                gx = (w00 * tpl[ty, tx, 1] + w01 * tpl[ty, tx + 1, 1]
                      + w10 * tpl[ty + 1, tx, 1] + w11 * tpl[ty + 1, tx + 1, 1])
                gy = (w00 * tpl[ty, tx, 2] + w01 * tpl[ty, tx + 1, 2]
                      + w10 * tpl[ty + 1, tx, 2] + w11 * tpl[ty + 1, tx + 1, 2])
                val = vals[k]
                res = val - (gi * v + oi)
                j0 = -gi * gx
                j1 = -gi * gy
                a00 += j0 * j0
                a01 += j0 * j1
                a02 += j0 * v
                a03 += j0
                a11 += j1 * j1
                a12 += j1 * v
                a13 += j1
                a22 += v * v
                a23 += v
                a33 += 1.0
                b0 += j0 * res
                b1 += j1 * res
                b2 += v * res
                b3 += res
                ssr += res * res
                sum_i += val
                sum_i2 += val * val
            if a33 < 8:
                quality[i] = 0.0
                break
            sst = sum_i2 - sum_i * sum_i / a33
            quality[i] = 1.0 - ssr / sst if sst > 0 else 0.0
            a[0, 0] = a00
            a[0, 1] = a[1, 0] = a01
            a[0, 2] = a[2, 0] = a02
            a[0, 3] = a[3, 0] = a03
            a[1, 1] = a11
            a[1, 2] = a[2, 1] = a12
            a[1, 3] = a[3, 1] = a13
            a[2, 2] = a22
            a[2, 3] = a[3, 2] = a23
            a[3, 3] = a33
            b[0] = b0
            b[1] = b1
            b[2] = b2
            b[3] = b3
            if not _solve4(a, b, step):
                break
            sx = step[0]
            sy = step[1]
            norm = math.sqrt(sx * sx + sy * sy)
            if norm > max_step:
                sx *= max_step / norm
                sy *= max_step / norm
            xs[i] = xi + sx
            ys[i] = yi + sy
            gain[i] = gi + step[2]
            offset[i] = oi + step[3]
            if norm < tol:
                break


def _template(grey, x, y, gain, offset, member, spans, rt):
    n = 2 * int(math.ceil(rt * OVERSAMPLE)) + 5
    acc = np.zeros((n, n))
    cnt = np.zeros((n, n))
    _stack_template(grey, x, y, gain, offset, member, *spans, float(OVERSAMPLE), acc, cnt)
    # Normalised smoothing (0.35 px): fills fine cells no pixel landed in and
    # averages the stack's noise; symmetric, so it moves no centre.
    sigma = 0.35 * OVERSAMPLE
    acc = cv2.GaussianBlur(acc, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
    cnt_s = cv2.GaussianBlur(cnt, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(cnt_s > 1e-3, acc / cnt_s, np.nan)
    finite = np.isfinite(t)
    if not finite.any():
        # Nothing owned any pixel (no member bead): a flat template, which
        # matches nothing, so every candidate is rejected downstream.
        return np.zeros_like(t)
    # Cells no sample reached (far corners) take the outskirts' level.
    edge = finite[0] if finite[0].any() else finite
    fill = np.median((t[0] if finite[0].any() else t)[edge])
    return np.where(finite, t, fill)


@functools.cache
def _diamond(r):
    # The cells within r steps of the middle, |dx| + |dy| <= r.
    k = np.abs(np.arange(-r, r + 1))
    return (k[:, None] + k[None, :] <= r).astype(np.uint8)


def _packed(t, informative=0.05, interior=None):
    # (value, d/dx, d/dy, use) per fine cell, gradients per px, interleaved
    # so that one bilinear lookup touches two cache lines. Pixels where
    # the template is flat (|grad| under `informative` of its largest) carry
    # no position information and are skipped by the fit; so are those
    # within `interior` = (cy, cx, radius) [cells] when given.
    ty, tx = np.gradient(t)
    mag = np.hypot(tx, ty)
    use = mag >= informative * mag.max()
    # Grow the mask by one pixel (OVERSAMPLE cells, as far as a cross
    # dilation repeated that often reaches) so a bilinear lookup near its
    # border still counts, and keep the inside of the disc for the gain and
    # offset.
    use = cv2.dilate(use.astype(np.uint8), _diamond(OVERSAMPLE)) > 0
    if interior is not None:
        cy, cx, radius = interior
        rows, cols = np.ogrid[:t.shape[0], :t.shape[1]]
        use &= (rows - cy) ** 2 + (cols - cx) ** 2 >= radius ** 2
    return np.ascontiguousarray(
        np.stack([t, tx * OVERSAMPLE, ty * OVERSAMPLE, use.astype(float)], axis=-1))


def template_centre(t, r_px, symmetric_below=None):
    """Where the bead's centre lies in its template, and the apparent radius.

    A bead that looks the same from opposite sides (back light, ring light)
    has its centre at its point of symmetry, found from the well-sampled
    inside of the template. Lighting from one side breaks that symmetry and
    moves it toward the highlight; then only the silhouette defines the
    centre (`_silhouette`).

    Parameters
    ----------
    t : (M, M) float ndarray
        The template, ``OVERSAMPLE`` cells per px, nominal centre in the
        middle.
    r_px : float, [px]
        Expected bead radius.
    symmetric_below : float or None
        Largest relative point asymmetry (rms of T(u) - T(-u) over rms
        contrast) for which the template counts as symmetric;
        `SYMMETRIC_BELOW` when None.

    Returns
    -------
    dx, dy : float, [px]
        Offset of the bead's centre from the template's middle.
    radius : float, [px]
        Apparent bead radius (steepest silhouette edge).
    asymmetry : float
        The relative point asymmetry about the centre of symmetry.
    """
    below = SYMMETRIC_BELOW if symmetric_below is None else symmetric_below
    sx, sy, asym = _symmetry_centre(t, 0.9 * r_px, give_up_above=4.0 * below)
    symmetric = asym < below
    ax, ay, radius = _silhouette(t, r_px, fit=not symmetric)
    if symmetric:
        return sx, sy, radius, asym
    return ax, ay, radius, asym


def _symmetry_centre(t, r_px, reach=0.6, give_up_above=np.inf):
    # Minimise the mean of (T(s + u) - T(s - u))^2 over |u| < r_px, u on a
    # grid of ~1500 points (the template is smooth at that spacing): a 5x5
    # grid of shifts s up to `reach` px, then a finer one, each refined by a
    # quadratic fit through the best shift and its neighbours. A template
    # whose asymmetry after the coarse grid still exceeds `give_up_above`
    # is lit from one side (0.3-0.6; the fine grid moves the shift by
    # < 0.15 px, which cannot bring it near the ~0.02 of a symmetric bead):
    # the fine grid is skipped and the coarse figure returned.
    c = (t.shape[0] - 1) / 2.0
    o = OVERSAMPLE
    spacing = max(0.25, r_px * math.sqrt(math.pi / 1500.0))
    g = np.arange(-r_px, r_px + 0.5 * spacing, spacing)
    ux, uy = np.meshgrid(g, g)
    keep = ux ** 2 + uy ** 2 < r_px ** 2
    ux, uy = ux[keep], uy[keep]
    spread = _sample(t, c + o * uy, c + o * ux).std() + 1e-12
    tc = np.ascontiguousarray(t, dtype=np.float64)

    def cost(sx, sy):
        # The cost of a whole grid of shifts (arrays sx, sy) at once.
        sx, sy = np.broadcast_arrays(np.asarray(sx, dtype=float), np.asarray(sy, dtype=float))
        out = np.empty(sx.size)
        _asymmetry(tc, c, float(o), uy, ux, sy.ravel().copy(), sx.ravel().copy(), out)
        return out.reshape(sx.shape)

    best = (0.0, 0.0)
    for step in (reach / 2.0, reach / 10.0):
        offs = np.arange(-2, 3) * step
        grid = cost(best[0] + offs[None, :], best[1] + offs[:, None])
        iy, ix = np.unravel_index(np.argmin(grid), grid.shape)
        iy = min(max(iy, 1), len(offs) - 2)
        ix = min(max(ix, 1), len(offs) - 2)
        # The cost has a minimum; _parabola locates maxima.
        fx = _parabola(-grid[iy, ix - 1], -grid[iy, ix], -grid[iy, ix + 1])
        fy = _parabola(-grid[iy - 1, ix], -grid[iy, ix], -grid[iy + 1, ix])
        best = (best[0] + (offs[ix] + fx * step), best[1] + (offs[iy] + fy * step))
        if math.sqrt(grid.min() / 2.0) / spread > give_up_above:
            break
    # 0 for a point-symmetric template, ~1 for an unrelated pair of halves.
    return best[0], best[1], float(math.sqrt(cost(*best) / 2.0) / spread)


def _silhouette(t, r_px, fit=True):
    """Centre and radius of a template's silhouette, on the fine grid.

    Parameters
    ----------
    t : (M, M) float ndarray
        The template (``OVERSAMPLE`` cells per px), nominal centre in the
        middle.
    r_px : float, [px]
        Expected bead radius.

    Returns
    -------
    dx, dy : float, [px]
        Offset of the silhouette's centre from the template's middle.
    radius : float, [px]
        Radius of the steepest edge (the apparent bead radius).
    """
    c = (t.shape[0] - 1) / 2.0
    o = OVERSAMPLE
    theta = np.linspace(0.0, 2 * np.pi, 120, endpoint=False)
    # Outside the inner structure (the ring light's annulus ends by 0.75 R).
    radii = np.arange(0.85 * r_px, (FOOTPRINT_R - 0.05) * r_px, 0.05)
    qx = c + o * radii[None, :] * np.cos(theta)[:, None]
    qy = c + o * radii[None, :] * np.sin(theta)[:, None]
    prof = _sample(t, qy, qx)
    contrast = np.sign(np.median(prof[:, 0]) - np.median(prof[:, -1])) or 1.0
    slope = -contrast * np.gradient(prof, axis=1)
    k = np.argmax(np.where(radii <= 1.15 * r_px, slope, -np.inf), axis=1)
    rows = np.arange(len(theta))
    peak = slope[rows, k]
    # The edge is read on the outer flank of the gradient peak, where it falls
    # to half: that flank is the blurred step alone, while shading inside
    # the bead (a dark limb on the side away from the lamp) moves the peak
    # itself by different amounts on different sides.
    half = 0.5 * peak
    # The first radius beyond the peak where the slope is down to half, and
    # the linear interpolation between it and the radius before.
    below = (np.arange(radii.size)[None, :] > k[:, None]) & (slope <= half[:, None])
    j1 = np.argmax(below, axis=1)
    j0 = np.maximum(j1 - 1, 0)
    lo, hi = slope[rows, j0], slope[rows, j1]
    with np.errstate(divide="ignore", invalid="ignore"):
        edge = np.where(below.any(axis=1), radii[j0] + 0.05 * (lo - half) / (lo - hi), np.nan)
    ok = np.isfinite(edge)
    edge = np.where(ok, edge, radii[k])
    if fit:
        edge = _fit_edges(t, theta, edge, c)
        ok &= np.isfinite(edge)
    edge = np.where(ok, edge, 0.0)
    ex = edge * np.cos(theta)
    ey = edge * np.sin(theta)
    # Rays with a weak edge (where the stack saw few void-facing beads) and
    # outliers of a first fit do not vote.
    use = ok & (peak > 0.5 * np.median(peak))
    for _ in range(2):
        if use.sum() < 3:
            break
        a, b, rad = _circle(ex[use], ey[use])
        resid = np.hypot(ex - a, ey - b) - rad
        mad = np.median(np.abs(resid[use])) + 1e-6
        use = use & (np.abs(resid) < 4.0 * mad)
    if use.sum() < 3:
        # No edge to fit a circle to (a first coarse round of a dim
        # ring-lit bed at 12 px per bead stacked a mean bead of 0.15
        # contrast without one): the template's middle, the radius unknown.
        return 0.0, 0.0, float("nan")
    a, b, _ = _circle(ex[use], ey[use])
    # The apparent radius is read at the peak (the flank's half-height point
    # lies ~1.2 blur sigma beyond the edge).
    return a, b, float(np.median(radii[k[use]]))


def _fit_edges(t, theta, start, c):
    # Edge radius on each ray by fitting the blurred image of a step whose
    # inside slopes linearly: p(r) = bg + A Phi(z) + B sigma (z Phi(z) +
    # phi(z)), z = (edge - r) / sigma. Shading inside the bead (the bright
    # side's limb falls steeply, the dark side's does not) then moves the
    # slope term, not the edge. bg, A, B are linear (solved exactly for
    # every trial edge); the blur sigma is shared by all rays; the edge is
    # searched within 1.5 px of ``start`` and refined by a parabola.
    o = OVERSAMPLE
    offsets, shifts, basis = _edge_basis()
    r = start[:, None] + offsets[None, :]
    prof = _sample(t, c + o * r * np.sin(theta)[:, None], c + o * r * np.cos(theta)[:, None]).T
    # Residual sum of squares of every (blur, trial edge, ray) least-squares
    # fit at once: the profile's energy less its projection on the
    # orthonormal basis of the model for that blur and edge. The constant
    # term is the same for all of them: the profile's energy about its mean
    # less its projection on the two other terms' basis vectors.
    energy = ((prof - prof.mean(0)) ** 2).sum(0)

    def rss(b):
        proj = (b.reshape(-1, prof.shape[0]) @ prof).reshape(b.shape[:-2] + (2, -1))
        return energy - (proj ** 2).sum(-2)

    # The blur from every other trial edge (0.1 px apart the search picks
    # the blur the full one does on the benchmark photos; 0.2 px apart it
    # took a neighbouring blur on one), half the products; then every trial
    # edge at that blur.
    blur = np.argmin(rss(basis[:, ::2]).min(1).sum(-1))
    best = rss(basis[blur])
    i = np.clip(np.argmin(best, axis=0), 1, shifts.size - 2)
    rays = np.arange(theta.size)
    frac = _parabola(-best[i - 1, rays], -best[i, rays], -best[i + 1, rays])
    edge = start + shifts[i] + frac * 0.05
    edge[(np.argmin(best, axis=0) == 0) | (np.argmin(best, axis=0) == shifts.size - 1)] = np.nan
    return edge


@functools.cache
def _edge_basis():
    # The profile's offsets from the start (+-4 px, every 0.1 px), the trial
    # edges (within 1.5 px of the start, every 0.05 px) and, for each blur
    # sigma (0.5-3 px) and trial edge, the two vectors that complete the
    # constant to an orthonormal basis (Gram-Schmidt) of the model's terms
    # 1, Phi(z), sigma (z Phi(z) + phi(z)) at the offsets: the same for
    # every template, so computed once.
    offsets = np.arange(-4.0, 4.0001, 0.1)
    shifts = np.arange(-1.5, 1.5001, 0.05)
    bases = []
    for sigma in np.arange(0.5, 3.01, 0.25):
        z = (shifts[:, None] - offsets[None, :]) / sigma
        cdf = special.ndtr(z)
        ramp = sigma * (z * cdf + np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))
        q0 = np.full_like(z, 1.0 / math.sqrt(offsets.size))
        q1 = cdf - (cdf @ q0[0])[:, None] * q0
        q1 /= np.linalg.norm(q1, axis=1, keepdims=True)
        q2 = ramp - (ramp @ q0[0])[:, None] * q0
        q2 -= (q2 * q1).sum(1, keepdims=True) * q1
        q2 /= np.linalg.norm(q2, axis=1, keepdims=True)
        bases.append(np.stack([q1, q2], axis=1))
    return offsets, shifts, np.array(bases)


def _circle(x, y):
    # Algebraic circle fit (Kasa): x^2 + y^2 = 2 a x + 2 b y + c.
    m = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(m, x * x + y * y, rcond=None)
    return float(a), float(b), float(math.sqrt(c + a * a + b * b))


def refine_centres(grey, x, y, d_px, bounds, strength=None, min_quality=0.5, rounds=2,
                   iters=(4, 2), symmetric_below=None, light=None, interior_r=None):
    """Refine candidate centres against the photo's own mean bead.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
        The photo.
    x, y : (N,) float ndarray, [px]
        Starting centres (within ~0.2 d).
    d_px : float, [px]
        Expected bead diameter.
    bounds : tuple of 4 float, [px]
        ``(left, right, top, bottom)``: pixels outside are not used.
    strength : (N,) float ndarray or None
        Candidate strength (`find_candidates`); the first mean bead is
        stacked from the stronger half only, so stray candidates do not blur
        it. All candidates when None.
    min_quality : float
        Only candidates matching at least this well build the next mean bead;
        those below half of it after a round take no further part (they
        would claim pixels of the real beads around them).
    rounds : int
        Template rebuilds.
    iters : tuple of int
        Gauss-Newton iterations after each rebuild (the last entry repeats):
        the first round starts ~0.05 d off, later ones within ~0.002 d.
    symmetric_below : float or None
        Passed to `template_centre`: how point-symmetric the mean bead must
        be to be centred on its point of symmetry.
    light : ndarray or None
        The light across the photo (``anchor["light"]`` of an earlier call,
        at any binning), divided out before the first round. When None, the
        first round maps it from the beads' gains for the rounds after it.
    interior_r : float or None
        The fit leaves out the bead's interior within this fraction of its
        radius: only the silhouette places it (under back light the
        interior shows the diffuser through the glass, its bright spot moved
        by parallax with the bead's place in the field).

    Returns
    -------
    x, y : (N,) float ndarray, [px]
        Refined centres.
    quality : (N,) float ndarray
        Fraction of each bead's pixel variance the template explains (1 is
        a perfect match); below ``min_quality`` for candidates dropped.
    anchor : dict
        How the mean bead was centred: ``"anchor"`` (``"symmetry"`` or
        ``"silhouette"``), its ``"asymmetry"``, ``"d_silhouette_px"``, the
        diameter of its steepest edge, ``"gain"``, each bead's contrast
        relative to the mean bead's ((N,) array), and ``"light"``, the light
        divided out (None if none was).
    """
    x = np.array(x, dtype=np.float64)
    y = np.array(y, dtype=np.float64)
    n = x.size
    quality = np.zeros(n)
    if n == 0:
        return x, y, quality, {"anchor": None, "asymmetry": float("nan"),
                               "d_silhouette_px": float("nan"), "gain": np.zeros(0)}
    grey = np.ascontiguousarray(grey, dtype=np.float32)
    rt = FOOTPRINT_R * 0.5 * d_px
    # A neighbour's blurred edge reaches ~1 px + 2% of d beyond its disc.
    r_excl = 0.5 * d_px + 1.0 + 0.02 * d_px
    gain = np.ones(n)
    offset = np.zeros(n)
    member = np.ones(n, dtype=bool)
    if strength is not None and n >= 10:
        member = np.asarray(strength) >= np.median(strength)
    alive = np.arange(n)
    if light is not None:
        grey = divide_light(grey, light)
    radius, asymmetry = float("nan"), float("nan")
    for round_ in range(rounds):
        xa, ya = x[alive], y[alive]
        ga, oa, qa = gain[alive], offset[alive], quality[alive]
        spans = owned_spans(xa, ya, rt, r_excl, bounds, grey.shape)
        t = _template(grey, xa, ya, ga, oa, member[alive], spans, rt)
        if not t.std() > 0:
            # No mean bead to fit (nothing like a bead anywhere).
            quality[alive] = 0.0
            break
        dx, dy, radius, asymmetry = template_centre(t, 0.5 * d_px, symmetric_below)
        # The fit reads the template about its anchored centre, so it carries
        # the centres onto it in the same pass.
        c = (t.shape[0] - 1) // 2
        interior = (None if interior_r is None else
                    (c + dy * OVERSAMPLE, c + dx * OVERSAMPLE,
                     interior_r * 0.5 * d_px * OVERSAMPLE))
        _fit_beads(grey, xa, ya, ga, oa, *spans, _packed(t, interior=interior),
                   c + dy * OVERSAMPLE, c + dx * OVERSAMPLE, float(OVERSAMPLE),
                   iters[min(round_, len(iters) - 1)], 0.1 * d_px, 1e-3, qa)
        x[alive], y[alive], gain[alive], offset[alive], quality[alive] = xa, ya, ga, oa, qa
        good = qa >= min_quality
        if light is None and round_ + 1 < rounds and good.sum() >= 30:
            # Light falls off across the photo (vignetting, a lamp to one
            # side); across one bead that slope would pull the fit toward the
            # brighter side, toward the middle of the photo. The beads' gains
            # map the light: divide it out for the rounds that follow.
            light = fit_light(xa[good], ya[good], ga[good], grey.shape)
            if light is not None:
                grey = divide_light(grey, light)
                at = light_at(light, x, y, grey.shape)
                gain = gain / at
                offset = offset / at
        # Only clear matches build the next mean bead; doubtful ones (dim,
        # low-contrast beads match worse in the blurrier first template) are
        # fitted once more before they are judged.
        member[alive] = good
        alive = alive[qa >= 0.5 * min_quality]
        if alive.size == 0:
            break
    anchor = None if not np.isfinite(asymmetry) else (
        "symmetry" if asymmetry < SYMMETRIC_BELOW else "silhouette")
    return x, y, quality, {"anchor": anchor, "gain": gain,
                           "light": light,
                           "asymmetry": asymmetry, "d_silhouette_px": 2.0 * radius}
