"""The pixels each bead owns against the rule spelled out pixel by pixel."""

import numpy as np
import pytest

from imaging._spans import neighbour_lists, owned_spans


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def owner_map(x, y, spans, shape):
    # The runs painted into an image of owners (-1: nobody); a pixel in two
    # beads' runs fails the test.
    start, row, first, last = spans
    owner = np.full(shape, -1)
    for i in range(x.size):
        for k in range(start[i], start[i + 1]):
            assert (owner[row[k], first[k]:last[k] + 1] == -1).all()
            owner[row[k], first[k]:last[k] + 1] = i
    return owner


def rule(x, y, rt, r_excl, bounds, shape):
    # Each pixel goes to its nearest centre within rt, unless it lies within
    # r_excl of another centre too, and only inside bounds.
    rows, cols = np.mgrid[0:shape[0], 0:shape[1]]
    dist = np.hypot(cols[None] - x[:, None, None], rows[None] - y[:, None, None])
    nearest = dist.argmin(0)
    near = np.take_along_axis(dist, nearest[None], 0)[0]
    others_within = (dist < r_excl).sum(0) - (near < r_excl)
    expected = np.where((near <= rt) & (others_within == 0), nearest, -1)
    left, right, top, bottom = bounds
    expected[(cols < left) | (cols > right) | (rows < top) | (rows > bottom)] = -1
    return expected


@pytest.mark.parametrize("case", ["scattered", "packed"])
def test_spans_follow_the_rule(rng, case):
    # Non-square so a row/column swap fails; bounds cut into the beads.
    shape = (60, 80)
    if case == "scattered":
        x, y = rng.uniform(5, 75, 12), rng.uniform(5, 55, 12)
    else:
        # Touching and overlapping neighbours, as in a settled bed.
        gx, gy = np.meshgrid(np.arange(6.0, 78.0, 9.0), np.arange(5.0, 58.0, 8.0))
        x = (gx + rng.normal(0, 0.8, gx.shape)).ravel()
        y = (gy + rng.normal(0, 0.8, gy.shape)).ravel()
    rt, r_excl = 9.0, 6.0
    bounds = (3.0, 76.0, 2.0, 57.0)
    owner = owner_map(x, y, owned_spans(x, y, rt, r_excl, bounds, shape), shape)
    assert (owner == rule(x, y, rt, r_excl, bounds, shape)).all()


def test_spans_of_a_vertical_pair_and_of_twins():
    # A pair one above the other (their bisector is a row: no column to
    # round) splits the rows between them; two beads on one spot, neither
    # nearer than the other anywhere, own nothing.
    shape = (40, 30)
    x = np.array([15.0, 15.0, 6.0, 6.0])
    y = np.array([10.0, 21.0, 32.0, 32.0])
    rt, r_excl = 8.0, 6.5
    bounds = (0.0, 29.0, 0.0, 39.0)
    start, *_ = spans = owned_spans(x, y, rt, r_excl, bounds, shape)
    owner = owner_map(x, y, spans, shape)
    expected = rule(x, y, rt, r_excl, bounds, shape)
    assert start[2] == start[4]
    expected[expected >= 2] = -1
    assert (owner == expected).all()


def test_neighbour_lists_are_the_pairs_within_reach(rng):
    x, y = rng.uniform(0, 50, (2, 400))
    start, neighbours = neighbour_lists(x, y, 4.0)
    dist = np.hypot(x[:, None] - x[None], y[:, None] - y[None])
    for i in range(x.size):
        expected = np.nonzero((dist[i] < 4.0) & (np.arange(x.size) != i))[0]
        assert sorted(neighbours[start[i]:start[i + 1]]) == expected.tolist()
