"""Chessboard photos through a known camera, drawn without OpenCV's projection.

A pinhole camera (fx, fy, cx, cy; pixel (0, 0) centred at 0) with OpenCV's
radial model r_d = r (1 + k1 r^2 + k2 r^4) in normalised coordinates, written
here from its definition: every pixel is traced back (its 4 x 4 sub-pixel
samples) through the inverse of the distortion to the board's plane, so the
photos owe nothing to ``cv2.projectPoints`` or ``cv2.undistortPoints``.
"""

import math

import numpy as np

SIZE = (480, 360)  # width, height [px]; not square, so an x/y swap fails
K_TRUE = np.array([[420.0, 0.0, 243.3], [0.0, 424.0, 176.8], [0.0, 0.0, 1.0]])
DIST_TRUE = (-0.12, 0.0)  # k1, k2: a barrel lens, 2.4% at the photo's corner
PATTERN = (7, 5)  # inner corners (columns, rows)
SQUARE_MM = 12.0


def rotation(ax, ay, az):
    """Rotation matrix of turns about x, then y, then z, [degree]."""
    ax, ay, az = (math.radians(a) for a in (ax, ay, az))
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def distort_normalised(x, y, dist=DIST_TRUE):
    """OpenCV's radial model on normalised coordinates."""
    r2 = x * x + y * y
    g = 1.0 + dist[0] * r2 + dist[1] * r2 * r2
    return x * g, y * g


def undistort_normalised(xd, yd, dist=DIST_TRUE):
    """The inverse of `distort_normalised` (fixed point; converges for |k1| r^2 < 0.3)."""
    x, y = xd.copy(), yd.copy()
    for _ in range(12):
        r2 = x * x + y * y
        g = 1.0 + dist[0] * r2 + dist[1] * r2 * r2
        x, y = xd / g, yd / g
    return x, y


def project(points_cam, k=K_TRUE, dist=DIST_TRUE):
    """Camera-frame points (N, 3) [mm] -> photo px (x, y), through the lens."""
    x, y = points_cam[:, 0] / points_cam[:, 2], points_cam[:, 1] / points_cam[:, 2]
    xd, yd = distort_normalised(x, y, dist)
    return k[0, 0] * xd + k[0, 2], k[1, 1] * yd + k[1, 2]


def board_corners(r, t):
    """The inner corners in the camera frame, [mm], row by row."""
    gx, gy = np.meshgrid(np.arange(PATTERN[0]), np.arange(PATTERN[1]))
    board = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)]) * SQUARE_MM
    return board @ r.T + t


def render_board(r, t, seed=0, noise=0.01, board="chessboard"):
    """A photo of the board at pose (r, t), grey float in [0, 1], and its points' truth.

    The board's inner corner (0, 0) is the board frame's origin; squares of
    SQUARE_MM, a white border one square wide round them, grey beyond. With
    ``board="circles"``: dark discs of 0.3 SQUARE_MM radius at the same
    points (a symmetric circle grid) on the white board instead of squares.
    """
    w, h = SIZE
    sub = 3
    off = (np.arange(sub) + 0.5) / sub - 0.5
    u = (np.arange(w)[None, :, None, None] + off[None, None, None, :]).repeat(h, 0)
    v = (np.arange(h)[:, None, None, None] + off[None, None, :, None])
    u, v = np.broadcast_arrays(u, v)
    xd, yd = (u - K_TRUE[0, 2]) / K_TRUE[0, 0], (v - K_TRUE[1, 2]) / K_TRUE[1, 1]
    x, y = undistort_normalised(xd, yd)
    # The ray (x, y, 1) meets the board's plane n . (p - t) = 0.
    n = r[:, 2]
    lam = (n @ t) / (n[0] * x + n[1] * y + n[2])
    p = np.stack([lam * x - t[0], lam * y - t[1], lam - t[2]], axis=-1) @ r
    bx, by = p[..., 0] / SQUARE_MM, p[..., 1] / SQUARE_MM
    cols, rows = PATTERN
    on_squares = (bx > -1) & (bx < cols) & (by > -1) & (by < rows)
    on_board = (bx > -2) & (bx < cols + 1) & (by > -2) & (by < rows + 1)
    if board == "circles":
        dark = np.hypot(bx - np.rint(bx), by - np.rint(by)) < 0.3
        on_squares = (bx > -0.5) & (bx < cols - 0.5) & (by > -0.5) & (by < rows - 0.5)
    else:
        dark = (np.floor(bx) + np.floor(by)) % 2 == 0
    value = np.where(on_board, 0.9, 0.45)
    value = np.where(on_squares & dark, 0.08, value)
    grey = value.mean(axis=(2, 3))
    grey += np.random.default_rng(seed).normal(0.0, noise, grey.shape)
    return np.clip(grey, 0, 1).astype(np.float32), project(board_corners(r, t))


# Board poses: in the photo's corners and along its edges (where the lens
# bends most) and tilted up to 30 degrees about both axes in the middle.
POSES = [((10, -10, 0), (-98, -72, 200)), ((-10, 10, 3), (22, -72, 200)),
         ((10, 10, -3), (-98, 22, 200)), ((-10, -10, 0), (22, 22, 200)),
         ((0, 15, 0), (-38, -66, 200)), ((0, -15, 0), (-38, 24, 200)),
         ((15, 0, 5), (-100, -24, 200)), ((-15, 0, -5), (14, -24, 200)),
         ((25, 0, 5), (-40, -20, 200)), ((-25, 0, -5), (-40, -28, 200)),
         ((0, 30, 0), (-30, -24, 200)), ((20, -25, 8), (-45, -24, 190))]


def pose(k):
    """The k-th pose as (r, t): rotation matrix and translation [mm]."""
    angles, t = POSES[k]
    return rotation(*angles), np.asarray(t, dtype=float)
