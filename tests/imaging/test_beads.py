"""The compiled pieces of the bead fit against direct (slow, obvious) versions."""

import math

import cv2
import numpy as np
import pytest
from scipy import ndimage

from imaging import _beads
from imaging._spans import owned_spans


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_sample_is_linear_interpolation(rng):
    t = rng.random((41, 37))
    qy = rng.uniform(0, 40, 500)
    qx = rng.uniform(0, 36, 500)
    expected = ndimage.map_coordinates(t, [qy, qx], order=1)
    # Both are the same bilinear formula: only rounding differs.
    assert np.allclose(_beads._sample(t, qy, qx), expected, rtol=0, atol=1e-12)
    # Broadcasting keeps the shape; outside the grid is 0.
    assert _beads._sample(t, qy[:3, None], qx[None, :4]).shape == (3, 4)
    assert _beads._sample(t, np.array([-1.0, 10.0]), np.array([5.0, 37.5])).tolist() == [0, 0]


@pytest.mark.parametrize("shape", [(31, 44), (200, 173), (577, 641)])
@pytest.mark.parametrize("radial", [True, False])
def test_ring_filter_is_filter2d_with_replicated_borders(rng, shape, radial):
    # The FFT against the kernel's spectrum stands for cv2.filter2D: the
    # same correlation, the border replicated, whatever the copy's size (a
    # tile smaller than one FFT block, sizes of no block's multiple). Both
    # work in float32, so they agree to its rounding: 1e-6 of the largest
    # response over a few hundred terms (the spectra are kept between
    # calls, so a second call must agree as the first does).
    image = cv2.GaussianBlur(rng.random(shape).astype(np.float32), (0, 0), 1.5)
    image[:, : shape[1] // 3] += 0.5
    ring, radial_kernel = _beads._ring_kernels(6.0, 9)
    expected = cv2.filter2D(image, -1, radial_kernel if radial else ring,
                            borderType=cv2.BORDER_REPLICATE)
    for _ in range(2):
        got = _beads._ring_filter(image, 6.0, 9, radial)
        assert got.shape == image.shape and got.dtype == np.float32
        assert np.max(np.abs(got - expected)) <= 1e-6 * np.max(np.abs(expected))


def test_a_template_without_an_edge_has_no_silhouette():
    # A flat mean bead has no edge to fit a circle to: the template's
    # middle, the radius unknown, and no numpy warning from an empty fit
    # (the suite turns warnings into errors).
    t = np.full((69, 69), 0.4)
    dx, dy, radius = _beads._silhouette(t, 6.0)
    assert (dx, dy) == (0.0, 0.0) and math.isnan(radius)


def test_ring_kernels_do_not_depend_on_the_radius_type_or_call_order():
    # The cache takes 6.5 and np.float64(6.5) for one key: whichever came first
    # made the kernels for both, and a photo's centres then depended, in their
    # last bits, on the photos processed before it in the same process.
    kernels = {}
    for first in (6.5, np.float64(6.5)):
        _beads._ring_kernels.cache_clear()
        kernels[type(first)] = _beads._ring_kernels(first, 10)
    (ring_a, radial_a), (ring_b, radial_b) = kernels.values()
    assert ring_a.dtype == ring_b.dtype and radial_a.dtype == radial_b.dtype
    assert np.array_equal(ring_a, ring_b) and np.array_equal(radial_a, radial_b)


def test_suppress_close_is_greedy_strongest_first(rng):
    # A chain: b is within reach of a (stronger) and c of b, not of a. The
    # greedy rule drops b, and b, dropped, suppresses nothing: c stays.
    x = np.array([0.0, 1.0, 2.0])
    y = np.zeros(3)
    assert _beads.suppress_close(x, y, 1.5).tolist() == [True, False, True]
    # Random points against the rule spelled out pair by pair.
    x, y = rng.uniform(0, 30, (2, 300))
    keep = np.ones(x.size, dtype=bool)
    for i in range(x.size):
        if keep[i]:
            far = np.hypot(x[i + 1:] - x[i], y[i + 1:] - y[i]) > 2.0
            keep[i + 1:] &= far
    assert (_beads.suppress_close(x, y, 2.0) == keep).all()


def test_edge_basis_gives_the_least_squares_residual(rng):
    # The residual of the step model's least-squares fit, from the profile's
    # energy about its mean and the two basis vectors, equals lstsq's on
    # the raw terms.
    offsets, shifts, basis = _beads._edge_basis()
    assert basis.shape == (11, shifts.size, 2, offsets.size)
    profile = rng.random(offsets.size)
    centred = profile - profile.mean()
    for k_sigma, k_shift in ((0, 0), (4, 30), (10, 60)):
        sigma = 0.5 + 0.25 * k_sigma
        z = (shifts[k_shift] - offsets) / sigma
        cdf = 0.5 * (1 + np.vectorize(math.erf)(z / math.sqrt(2)))
        ramp = sigma * (z * cdf + np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi))
        design = np.column_stack([np.ones_like(z), cdf, ramp])
        _, (rss,), *_ = np.linalg.lstsq(design, profile, rcond=None)
        q = basis[k_sigma, k_shift]
        assert np.allclose(q @ q.T, np.eye(2), atol=1e-12)
        assert np.allclose(q.sum(1), 0.0, atol=1e-12)
        assert centred @ centred - ((q @ profile) ** 2).sum() == pytest.approx(rss, abs=1e-10)


@pytest.mark.parametrize("anchor", [(0.0, 0.0), (0.3, -0.45)])
def test_fit_recovers_a_bead_drawn_from_the_template(rng, anchor):
    # A bead drawn with the fit's own model (gain x template + offset, the
    # template read at the bead's subpixel position) is found where it was
    # drawn, whatever its phase and wherever in the template its centre
    # lies (anchor, [px] from the middle): Gauss-Newton on an exact model
    # converges to the truth (to its 1e-3 px stopping step).
    o = _beads.OVERSAMPLE
    r_px = 6.0
    n = 2 * int(math.ceil(1.3 * r_px * o)) + 5
    c = (n - 1) / 2
    cy, cx = c + o * anchor[0], c + o * anchor[1]
    fy, fx = np.mgrid[0:n, 0:n]
    rho = np.hypot(fx - cx, fy - cy) / o
    t = 1.0 / (1.0 + np.exp((rho - r_px) / 0.6))
    tpl = _beads._packed(t)
    h, w = 40, 50
    for x_true, y_true in rng.uniform(18, 22, (5, 2)):
        rows, cols = np.mgrid[0:h, 0:w]
        img = 0.2 + 0.7 * _beads._sample(t, cy + o * (rows - y_true), cx + o * (cols - x_true))
        xs, ys = np.array([x_true + 0.4]), np.array([y_true - 0.3])
        spans = owned_spans(xs, ys, 1.3 * r_px, r_px + 1.0, (0, w - 1, 0, h - 1), (h, w))
        gain, offset, quality = np.ones(1), np.zeros(1), np.zeros(1)
        _beads._fit_beads(img.astype(np.float32), xs, ys, gain, offset, *spans, tpl, cy, cx,
                          float(o), 10, 1.0, 1e-4, quality)
        # float32 pixels carry the model to ~1e-7 relative: far below 1e-3 px.
        assert xs[0] == pytest.approx(x_true, abs=1e-3)
        assert ys[0] == pytest.approx(y_true, abs=1e-3)
        assert gain[0] == pytest.approx(0.7, rel=1e-3)
        assert quality[0] > 0.999


def test_threefold_near_finds_an_interstice_its_spot_is_off():
    # Three dark discs touching round a bright interstice (d = 40 px, on a
    # 4x supersampled grid): at the interstice the grey on a circle of 0.2 d
    # is threefold, 0.07 d off it (where a template fit left a match) much
    # less so (on a rig photo 0.23 of 0.43: under 0.8 of it). The grid of
    # `threefold_near` about that spot, 0.025 d apart, has a point 0.005 d
    # from the interstice, where the share has fallen by a sixth of the
    # third it falls over 0.03 d (0.43 to 0.30 on that photo): within a
    # tenth. Inside a disc, flat, only the noise floor is left.
    d, n = 40.0, 4
    sub = (np.arange(200 * n) + 0.5) / n
    yy, xx = np.meshgrid(sub, sub, indexing="ij")
    centre = np.array([100.0, 100.0])
    beads = [centre + d / math.sqrt(3) * np.array([math.cos(a), math.sin(a)])
             for a in np.radians([90.0, 210.0, 330.0])]
    dark = np.zeros(xx.shape, dtype=bool)
    for bx, by in beads:
        dark |= (xx - bx) ** 2 + (yy - by) ** 2 < (0.5 * d) ** 2
    grey = np.where(dark, 0.2, 1.0).reshape(200, n, 200, n).mean(axis=(1, 3)).astype(np.float32)
    noise = 0.01
    at = _beads.threefold(grey, [centre[0]], [centre[1]], d, noise)[0]
    off = centre + 0.07 * d * np.array([1.0, 0.0])
    assert at > _beads.THREEFOLD_MAX
    assert _beads.threefold(grey, [off[0]], [off[1]], d, noise)[0] < 0.8 * at
    assert _beads.threefold_near(grey, [off[0]], [off[1]], d, noise)[0] > 0.9 * at
    inside = _beads.threefold_near(grey, [beads[0][0]], [beads[0][1]], d, noise)[0]
    assert inside < 0.1 * _beads.THREEFOLD_MAX
