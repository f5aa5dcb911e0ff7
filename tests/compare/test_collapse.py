"""The collapse ratio D and the rescaling."""

import numpy as np
import pytest

from compare import Curve, MinimumFit, collapse_metric, rescale

X = np.geomspace(0.1, 5.0, 12)


def curve(label, x, y, err=1e-4):
    return Curve(label, x, y, np.full(len(x), err))


def shape(x):
    return 1.0 + 0.0125 * np.log(x) ** 2


def test_identical_shapes_collapse():
    c = collapse_metric([curve("a", X, shape(X)), curve("b", X[2:] * 1.03, shape(X[2:] * 1.03))])
    assert c.n_pairs == 1
    assert c.ratio < 0.05  # only the linear-interpolation error between grid points


def test_different_shapes_do_not_collapse():
    c = collapse_metric([curve("a", X, shape(X)), curve("b", X, 1.0 + 0.03 * np.log(X) ** 2)])
    assert c.ratio > 0.3 and c.chi2_per_point > 100


def test_no_overlap_is_reported():
    c = collapse_metric([curve("a", X[:4], shape(X[:4])), curve("b", X[-4:], shape(X[-4:]))])
    assert c.n_pairs == 0 and np.isnan(c.ratio) and "overlap" in c.message


def test_pairs_restrict_the_comparison():
    cs = [curve("e", X, shape(X)), curve("s1", X, shape(X)), curve("s2", X, 2 * shape(X))]
    assert collapse_metric(cs, pairs=[(0, 1)]).ratio == pytest.approx(0.0, abs=1e-12)
    assert collapse_metric(cs).ratio > 1.0


def test_rescale():
    fit = MinimumFit("phi", 0.5, True, 20.0, 1.0, 0.05, 0.8, 0.0, 5, 1.0, 9.0, 9.0, "")
    x, y, e = rescale([10.0, 20.0, 40.0], [0.81, 0.80, 0.81], [0.001] * 3, fit)
    np.testing.assert_allclose(x, [0.5, 1.0, 2.0])
    np.testing.assert_allclose(y, [0.81 / 0.8, 1.0, 0.81 / 0.8])
    np.testing.assert_allclose(e, y * 0.001 / np.array([0.81, 0.80, 0.81]))
