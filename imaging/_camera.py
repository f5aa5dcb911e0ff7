"""A calibrated camera applied to points, and the calibration that makes it.

The lens is corrected on points, not on the photo: a bead's centroid, a
face's edge points, a hand-given corner are undistorted with the lab's
`acquisition.CameraModel` (OpenCV's ``undistortPoints`` with ``P = K``, so
the undistorted points stay in px of the same camera), which is cheaper
than remapping the photo and exact for points. The photo is resampled once,
onto the cell's frame (`imaging._frame.rectify`), through the same model.

``undistort_points(model, x, y) -> (u, v)`` and ``distort_points(model, u, v)
-> (x, y)`` (px, pixel (0, 0) centred at 0); ``calibrate_camera(paths, board,
pattern, square_mm) -> (model, report)`` runs OpenCV's board finders and
``calibrateCamera`` (``tapbed calibrate``).
"""

import math
from pathlib import Path

import cv2
import numpy as np

from acquisition import CameraModel, InputError, versions

from ._load import PhotoError, load_photo

__all__ = ["BOARDS", "MIN_VIEWS", "calibrate_camera", "distort_points", "find_board",
           "undistort_points"]

BOARDS = ("chessboard", "circles")
# Fewest board views a calibration is made from. Zhang's method needs three
# views of a plane in general position for the pinhole alone; the lens's
# distortion and a check of the fit by its residuals need more. OpenCV's
# guide asks for 10 or more; 5 is the least that is refused no further.
MIN_VIEWS = 5
# Fixed-point steps after cv2.undistortPoints (which stops after 5 fixed
# iterations: ~0.01 px off in the corners of a strongly barrelled photo):
# each multiplies the error by about the distortion's slope (< 0.3), so four
# bring it below 1e-4 px.
_REFINE_STEPS = 4


def _normalised(model, u, v):
    # px -> normalised pinhole coordinates (x / z, y / z) through K^-1.
    k = model.camera_matrix
    yn = (v - k[1, 2]) / k[1, 1]
    xn = (u - k[0, 2] - k[0, 1] * yn) / k[0, 0]
    return xn, yn


def distort_points(model, u, v):
    """Undistorted px -> the px the lens shows them at (OpenCV's projection).

    Parameters
    ----------
    model : acquisition.CameraModel
    u, v : array_like of float, [px]
        Points as an ideal pinhole camera with the model's matrix sees them.

    Returns
    -------
    x, y : ndarray of float, [px]
        The same points in the photo. Shape as ``u``.
    """
    u = np.asarray(u, dtype=float)
    v = np.broadcast_to(np.asarray(v, dtype=float), u.shape)
    if u.size == 0:
        return u.copy(), v.copy()
    xn, yn = _normalised(model, u.ravel(), v.ravel())
    pts = np.column_stack([xn, yn, np.ones_like(xn)])
    out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), model.camera_matrix,
                               np.asarray(model.dist_coeffs, dtype=float))
    out = out.reshape(-1, 2)
    return out[:, 0].reshape(u.shape), out[:, 1].reshape(u.shape)


def undistort_points(model, x, y):
    """Photo px -> undistorted px (``cv2.undistortPoints`` with ``P = K``, refined).

    Parameters
    ----------
    model : acquisition.CameraModel
    x, y : array_like of float, [px]
        Points in the photo (x = column, y = row).

    Returns
    -------
    u, v : ndarray of float, [px]
        Where an ideal pinhole camera with the model's matrix sees them;
        `distort_points` maps them back to within 1e-4 px. Shape as ``x``.
    """
    x = np.asarray(x, dtype=float)
    y = np.broadcast_to(np.asarray(y, dtype=float), x.shape)
    if x.size == 0:
        return x.copy(), y.copy()
    src = np.column_stack([x.ravel(), y.ravel()]).reshape(-1, 1, 2)
    out = cv2.undistortPoints(src, model.camera_matrix,
                              np.asarray(model.dist_coeffs, dtype=float),
                              P=model.camera_matrix).reshape(-1, 2)
    u, v = out[:, 0].copy(), out[:, 1].copy()
    for _ in range(_REFINE_STEPS):
        px, py = distort_points(model, u, v)
        u += x.ravel() - px
        v += y.ravel() - py
    return u.reshape(x.shape), v.reshape(x.shape)


def _board_points(board, pattern, square_mm):
    # The board's points in its own plane, [mm], in the order the finders
    # return them (row by row along the pattern's first dimension).
    cols, rows = pattern
    gx, gy = np.meshgrid(np.arange(cols), np.arange(rows))
    pts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(cols * rows)]) * square_mm
    return pts.astype(np.float32)


def find_board(grey, board, pattern):
    """The board's points in one photo, subpixel, or None when it is not found.

    Parameters
    ----------
    grey : (H, W) float32 ndarray in [0, 1]
    board : {"chessboard", "circles"}
        A chessboard (``pattern`` counts its inner corners) or a symmetric
        grid of circles (``pattern`` counts the circles).
    pattern : tuple of 2 int
        ``(columns, rows)``.

    Returns
    -------
    (N, 2) float32 ndarray or None, [px]
    """
    image = np.clip(grey * 255.0 + 0.5, 0, 255).astype(np.uint8)
    if board == "circles":
        found, centres = cv2.findCirclesGrid(image, pattern, flags=cv2.CALIB_CB_SYMMETRIC_GRID)
        return centres.reshape(-1, 2) if found else None
    found, corners = cv2.findChessboardCorners(
        image, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found:
        return None
    corners = corners.reshape(-1, 2)
    # The search window of cornerSubPix: a third of the nearest corners'
    # distance (half of it would reach the next corner's edges), at most
    # 11 px across each way (enough for any sharp corner).
    gap = float(np.min(np.hypot(*np.diff(corners.reshape(pattern[1], pattern[0], 2),
                                         axis=1).reshape(-1, 2).T)))
    half = int(max(2, min(11, gap / 3)))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    refined = cv2.cornerSubPix(image, corners.reshape(-1, 1, 2).astype(np.float32),
                               (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2)


def calibrate_camera(paths, board, pattern, square_mm, *, fit_k3=False):
    """A camera model from photos of a calibration board.

    Parameters
    ----------
    paths : sequence of path-like
        The photos (any format `imaging.load_photo` reads), one board pose
        each; the board seen at different tilts and across the field.
    board : {"chessboard", "circles"}
    pattern : tuple of 2 int
        ``(columns, rows)``: inner corners of a chessboard, circles of a grid.
    square_mm : float, [mm]
        The distance between neighbouring points (it sets no pixel
        quantity; it is kept in the file).
    fit_k3 : bool
        Fit the sixth-order radial term too (wide-angle lenses); by default
        k3 = 0, which a few views of an ordinary lens cannot pin down.

    Returns
    -------
    model : acquisition.CameraModel
    report : list of (path, str or None, float or None)
        Per photo: what was wrong (None when used) and its rms reprojection
        error in px.

    Raises
    ------
    InputError
        A bad board or pattern, fewer than `MIN_VIEWS` photos with the board
        found, photos of different sizes.
    """
    if board not in BOARDS:
        raise InputError("--board", None, f"expected one of {', '.join(BOARDS)}, got {board!r}")
    cols, rows = pattern
    if cols < 2 or rows < 2 or (board == "chessboard" and cols == rows):
        # A square chessboard pattern has no orientation: views come out
        # turned by 90 degrees against each other.
        raise InputError("--pattern", None, "expected COLSxROWS with both >= 2 (a chessboard's "
                                            f"inner corners, unequal), got {cols}x{rows}")
    if not (math.isfinite(square_mm) and square_mm > 0):
        raise InputError("--square-mm", None, f"expected a length > 0 mm, got {square_mm:g}")
    report, image_points, used, size = [], [], [], None
    for path in paths:
        try:
            grey, _ = load_photo(path)
        except PhotoError as err:
            report.append((path, f"unreadable ({err})", None))
            continue
        shape = (grey.shape[1], grey.shape[0])
        if size is not None and shape != size:
            report.append((path, f"{shape[0]} x {shape[1]} px, unlike the first photo's "
                                 f"{size[0]} x {size[1]} px", None))
            continue
        points = find_board(grey, board, pattern)
        if points is None:
            report.append((path, f"no {cols}x{rows} {board} found", None))
            continue
        size = shape
        image_points.append(points.astype(np.float32))
        used.append(len(report))
        report.append((path, None, None))
    if len(image_points) < MIN_VIEWS:
        raise InputError(None, None, f"the board was found in {len(image_points)} photo(s); "
                                     f"expected at least {MIN_VIEWS} (10 or more, tilted "
                                     "different ways and covering the field, calibrate well)")
    objects = [_board_points(board, pattern, square_mm)] * len(image_points)
    flags = 0 if fit_k3 else cv2.CALIB_FIX_K3
    rms, k, dist, _, _, sd, _, per_view = cv2.calibrateCameraExtended(
        objects, image_points, size, None, None, flags=flags)
    # One-sigma uncertainties of the fitted values from the corners' scatter
    # (OpenCV's covariance of the least-squares fit), kept in the file.
    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    sd = {name: float(v) for name, v in zip(names, sd.ravel())}
    for i, err in zip(used, per_view.ravel()):
        report[i] = (report[i][0], None, float(err))
    model = CameraModel(
        camera_matrix=k, dist_coeffs=tuple(float(v) for v in dist.ravel()), image_size=size,
        rms_px=float(rms),
        calibration={"board": board, "pattern": [int(cols), int(rows)],
                     "square_mm": float(square_mm), "views": len(image_points),
                     "fit_k3": bool(fit_k3), "sd": sd,
                     "photos": [Path(report[i][0]).name for i in used]},
        versions=versions("numpy", "cv2"))
    return model, report
