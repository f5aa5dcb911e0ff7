"""Synthetic photos of the whole rig: the cell as a lab camera sees it.

Written apart from `imaging.synthetic` and from the detector, so that neither
the detector's bead model nor the first renderer's looks are built into the
test photos. The scene is drawn in the cell's own frame (mm, x from the left
inner face, y up from the floor) and then photographed through a pinhole
camera with square pixels, turned in the frame (``rotation_deg``), tilted
about the horizontal axis (``keystone_deg``: vertical edges converge), with
radial lens distortion (``k1`` over the half-diagonal), optical blur, uneven
light, shot noise and JPEG compression.

What is in view: the back plate between the walls, the Plexiglass side
walls (``wall_mm`` thick, with their polished outer faces and a reflection
streak inside them), the Plexiglass floor bar, an aluminium frame with clamps
bolted over it, and the table beyond. Glare lines cross the front plate and
specks of dust sit on it.

Bead looks (``style``), each with per-photo random settings:

- ``"front"``: a lamp at a random position in front; Lambertian spheres with
  limb darkening, a specular lamp highlight, and each bead's shadow on the
  back plate, offset away from the lamp.
- ``"back"``: a diffuser behind the cell; glass beads dark with a bright
  transmitted spot that moves off centre with the bead's position in the
  field (parallax toward the camera axis) and a faint bright rim.
- ``"ring"``: a ring light round the lens; a bright annular highlight on
  each bead, a soft body, a dark rim.

Bead albedo varies bead to bead (``albedo_spread``).

``render_rig(x_mm, y_mm, d_mm, z_mm=None, *, cell_width_mm=28.0, style="front",
px_per_mm=26.0, rotation_deg=0.0, keystone_deg=0.0, k1=0.0, jpeg_quality=None,
seed=0, ...) -> (image uint8, truth dict)``
``cell_to_photo(truth, x_mm, y_mm)`` / ``photo_to_cell(truth, x_px, y_px)``
    The true maps between cell mm and photo px (distortion included).
``camera_model(truth)``
    The camera as an OpenCV model, as a lab's calibration would give it.
``stated_lens(truth)``
    The lens as the camera's EXIF states it (`synthetic.write_photo` writes
    it into PNG and JPEG files): the focal length rounded to whole mm.
``score_rig(x_mm, y_mm, truth, match_d=0.25) -> dict``
    Recall, precision and rms in the cell's frame.
"""

import math

import cv2
import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from acquisition import CameraModel

from ._window import measurement_window, packing_fraction

__all__ = ["RIG_STYLES", "camera_model", "cell_to_photo", "photo_to_cell", "render_rig",
           "score_rig", "stated_lens"]

RIG_STYLES = ("front", "back", "ring")

# Radiances (linear, white = 1) of the scene's parts per style.
_PLATE = {"front": 0.07, "back": 0.88, "ring": 0.33}
_WALL = {"front": 0.20, "back": 0.70, "ring": 0.46}
_FRAME = {"front": 0.48, "back": 0.04, "ring": 0.72}
_CLAMP = {"front": 0.26, "back": 0.02, "ring": 0.22}
_TABLE = {"front": 0.32, "back": 0.15, "ring": 0.18}
# Distance from the camera to the cell, [mm]: a lab camera 25 cm away.
_DISTANCE_MM = 250.0
_FULL_WELL_E = 5000.0
_READ_NOISE_E = 10.0


def _focal_px(truth_geom):
    # The pinhole's focal length [px]: the scale on the optical axis at the
    # camera's distance.
    return truth_geom["px_per_mm"] * _DISTANCE_MM


def _pose(truth_geom):
    # The camera: cell mm -> undistorted photo px, as a 3 x 3 homography.
    # The cell plane's point (X, Y) sits at (X - xc, -(Y - yc), 0) in a
    # plane frame (y down, as the photo's rows), tilted by the keystone
    # about its x axis, turned by the rotation about the optical axis, and
    # put _DISTANCE_MM in front of the lens; f makes the scale at the
    # optical axis px_per_mm.
    xc, yc = truth_geom["centre_mm"]
    tilt, turn = math.radians(truth_geom["keystone_deg"]), math.radians(truth_geom["rotation_deg"])
    rx = np.array([[1, 0, 0], [0, math.cos(tilt), -math.sin(tilt)],
                   [0, math.sin(tilt), math.cos(tilt)]])
    rz = np.array([[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0],
                   [0, 0, 1]])
    r = rz @ rx
    f = _focal_px(truth_geom)
    cx, cy = truth_geom["principal_px"]
    k = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    plane = np.array([[1.0, 0, -xc], [0, -1.0, yc], [0, 0, 1]])
    rt = np.column_stack([r[:, 0], r[:, 1], [0, 0, _DISTANCE_MM]])
    return k @ rt @ plane


def _distort(truth_geom, u, v):
    # Radial distortion about the photo's centre: r -> r (1 + k1 (r / R)^2),
    # R the half-diagonal (k1 < 0: barrel).
    cx, cy = truth_geom["principal_px"]
    half = truth_geom["half_diagonal_px"]
    du, dv = u - cx, v - cy
    g = 1.0 + truth_geom["k1"] * (du * du + dv * dv) / (half * half)
    return cx + du * g, cy + dv * g


def _undistort(truth_geom, u, v):
    # The inverse of _distort by fixed-point iteration (|k1| <= 0.05
    # converges to 1e-9 px in a dozen steps).
    cx, cy = truth_geom["principal_px"]
    half = truth_geom["half_diagonal_px"]
    k1 = truth_geom["k1"]
    du, dv = u - cx, v - cy
    pu, pv = du.copy(), dv.copy()
    for _ in range(20):
        g = 1.0 + k1 * (pu * pu + pv * pv) / (half * half)
        pu, pv = du / g, dv / g
    return cx + pu, cy + pv


def camera_model(truth):
    """The renderer's camera as the model a lab's calibration would give.

    Parameters
    ----------
    truth : dict
        From `render_rig`.

    Returns
    -------
    acquisition.CameraModel
        The pinhole's matrix (focal length ``px_per_mm`` times the camera's
        distance, 250 mm) and the lens as OpenCV's radial k1: the renderer's
        r -> r (1 + k1 (r / R)^2), R the half-diagonal, is OpenCV's with
        k1 (f / R)^2 on the normalised radius r / f.
    """
    f = _focal_px(truth)
    cx, cy = truth["principal_px"]
    h, w = truth["image_shape"]
    k1 = truth["k1"] * (f / truth["half_diagonal_px"]) ** 2
    return CameraModel(camera_matrix=[[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]],
                       dist_coeffs=(k1, 0.0, 0.0, 0.0, 0.0), image_size=(w, h),
                       source="imaging.synthetic_rig")


def stated_lens(truth):
    """The lens the renderer's camera states in its photos' EXIF.

    Parameters
    ----------
    truth : dict
        A photo's truth (`render_rig`): its scale and the sensor's pixels.

    Returns
    -------
    focal_length_mm : float, [mm]
        The thin lens that images the cell, at the camera's distance, onto
        the pinhole's focal length, rounded to whole mm as zoom lenses
        write it.
    pixel_pitch_mm : float, [mm]
    """
    pitch = truth["pixel_pitch_um"] * 1e-3
    image_mm = _focal_px(truth) * pitch
    # 1/F = 1/distance + 1/image distance.
    focal = 1.0 / (1.0 / _DISTANCE_MM + 1.0 / image_mm)
    return float(round(focal)), pitch


def cell_to_photo(truth, x_mm, y_mm):
    """Map cell points to the photo, as the rendering camera does.

    Parameters
    ----------
    truth : dict
        From `render_rig`.
    x_mm, y_mm : array_like of float, [mm]
        Cell coordinates (x from the left inner face, y up from the floor).

    Returns
    -------
    x_px, y_px : ndarray of float, [px]
    """
    h = np.asarray(truth["homography"])
    x = np.asarray(x_mm, dtype=float)
    y = np.asarray(y_mm, dtype=float)
    w = h[2, 0] * x + h[2, 1] * y + h[2, 2]
    u = (h[0, 0] * x + h[0, 1] * y + h[0, 2]) / w
    v = (h[1, 0] * x + h[1, 1] * y + h[1, 2]) / w
    return _distort(truth, u, v)


def photo_to_cell(truth, x_px, y_px):
    """The inverse of `cell_to_photo`: photo px -> cell mm."""
    u, v = _undistort(truth, np.asarray(x_px, dtype=float), np.asarray(y_px, dtype=float))
    h = np.linalg.inv(np.asarray(truth["homography"]))
    w = h[2, 0] * u + h[2, 1] * v + h[2, 2]
    return ((h[0, 0] * u + h[0, 1] * v + h[0, 2]) / w,
            (h[1, 0] * u + h[1, 1] * v + h[1, 2]) / w)


def _smooth_texture(rng, shape, scale_px):
    # Zero-mean texture of unit standard deviation with features ~scale_px.
    small = (max(2, int(shape[0] / scale_px) + 2), max(2, int(shape[1] / scale_px) + 2))
    t = cv2.resize(rng.standard_normal(small).astype(np.float32), (shape[1], shape[0]),
                   interpolation=cv2.INTER_CUBIC)
    return (t - t.mean()) / max(float(t.std()), 1e-6)


def _rect(scene, grid, x0, x1, y0, y1, value, alpha=1.0):
    # Paint the cell-mm rectangle [x0, x1] x [y0, y1] with anti-aliased edges.
    q, xa, ya = grid
    cols = (np.arange(scene.shape[1]) + 0.5) / q + xa
    rows = ya - (np.arange(scene.shape[0]) + 0.5) / q
    fx = np.clip((cols - x0) * q + 0.5, 0, 1) * np.clip((x1 - cols) * q + 0.5, 0, 1)
    fy = np.clip((rows - y0) * q + 0.5, 0, 1) * np.clip((y1 - rows) * q + 0.5, 0, 1)
    # Only the block the rectangle touches.
    (c,), (r,) = np.nonzero(fx), np.nonzero(fy)
    if c.size == 0 or r.size == 0:
        return
    block = scene[r[0]:r[-1] + 1, c[0]:c[-1] + 1]
    a = (alpha * fy[r[0]:r[-1] + 1, None] * fx[None, c[0]:c[-1] + 1]).astype(scene.dtype)
    block *= 1.0 - a
    block += a * np.float32(value)


def _bead_look(style, u, v, rho2, look, albedo, spot):
    # Radiance over one bead's disc, u, v in bead radii (v down), rho2 = u^2 + v^2.
    mu = np.sqrt(np.clip(1.0 - rho2, 0.0, 1.0))
    if style == "front":
        lx, ly, lz = look["lamp"]
        lambert = np.clip(u * lx + v * ly + mu * lz, 0.0, None)
        hx, hy, hz = look["half"]
        spec = np.clip(u * hx + v * hy + mu * hz, 0.0, None) ** look["shininess"]
        return (albedo * (0.06 + 0.62 * lambert * mu ** look["limb"])
                + look["highlight"] * spec)
    if style == "back":
        sx, sy = spot
        core = np.exp(-((u - sx) ** 2 + (v - sy) ** 2) / (2 * look["spot_r"] ** 2))
        rim = np.exp(-((np.sqrt(rho2) - 0.93) / 0.05) ** 2)
        return albedo * (0.05 + look["spot"] * core) + look["rim"] * rim
    ring = np.exp(-((np.sqrt(rho2) - look["ring_r"]) / look["ring_w"]) ** 2)
    return albedo * (0.20 + 0.22 * mu ** look["limb"]) + look["ring"] * ring - 0.12 * rho2 ** 4


def render_rig(x_mm, y_mm, d_mm, z_mm=None, *, cell_width_mm=28.0, style="front",
               px_per_mm=26.0, rotation_deg=0.0, keystone_deg=0.0, k1=0.0, jpeg_quality=None,
               seed=0, nominal_d_mm=1.0, margin_mm=4.0, wall_mm=4.0, gap_mm=1.15,
               blur_px=None, noise=1.0, glare=True, n_specks=None, albedo_spread=0.05,
               headroom_mm=6.0, pixel_pitch_um=4.0, noise_seed=None, view_top_mm=None):
    """Render a packing as a rig's camera photographs the whole cell.

    Parameters
    ----------
    x_mm, y_mm : (N,) array_like of float, [mm]
        Bead centres, x from the left inner face, y up from the floor.
    d_mm : float or (N,) array_like of float, [mm]
        Bead diameters (a spread of a few percent is the lab's).
    z_mm : (N,) array_like of float or None, [mm]
        Depth of each centre behind the front plate's inner face (decides
        which bead hides which); random in the gap when None.
    cell_width_mm : float, [mm]
        Distance between the inner faces of the side walls.
    style : {"front", "back", "ring"}
        Lighting, see the module's docstring.
    px_per_mm : float, [px/mm]
        Scale on the optical axis.
    rotation_deg : float, [degree]
        Turn of the cell in the frame (positive: counter-clockwise on the
        photo).
    keystone_deg : float, [degree]
        Tilt of the cell plane about its horizontal axis; the top leans away
        from the camera for positive values (the walls converge upward).
    k1 : float
        Radial distortion at the half-diagonal (-0.02: a point in the corner
        is drawn 2% nearer the centre).
    jpeg_quality : int or None
        JPEG compression at this quality, none when None.
    seed : int
        Seeds every random choice (looks, light, noise, specks, depths).
    nominal_d_mm : float, [mm]
        The disc diameter phi is counted with in the truth.
    margin_mm : float, [mm]
        The window's margin in the truth.
    wall_mm : float, [mm]
        Thickness of the Plexiglass side walls and floor bar.
    gap_mm : float, [mm]
        Front-to-back gap (for random depths).
    blur_px : float or None, [px]
        Optical blur (Gaussian sd); ``0.7 + 0.012 * d_px`` when None.
    noise : float
        Scale of shot and read noise (0: none).
    glare : bool
        Draw glare lines on the front plate and the reflection streaks in
        the walls.
    n_specks : int or None
        Dust specks; one per 30 mm^2 when None.
    albedo_spread : float
        Relative sd of the beads' brightness.
    headroom_mm : float, [mm]
        Empty cell shown above the highest bead.
    pixel_pitch_um : float, [um]
        The sensor's pixels: with the camera's distance it sets the lens
        the photo's EXIF states (`stated_lens`).
    noise_seed : int or None
        Seeds the shot and read noise alone, when given: the photos of one
        run share ``seed`` (the lamp, the looks, the specks on the plate,
        the glare) and differ in their packing and their noise.
    view_top_mm : float or None, [mm]
        Height above the floor the photo shows up to; the highest bead's top
        plus ``headroom_mm`` when None. A run's photos, taken by a camera
        that stays put, share one (and with it their size and pose).

    Returns
    -------
    image : (H, W) uint8 ndarray
    truth : dict
        JSON-ready: ``x_px, y_px`` (true centres in the photo), ``x_mm,
        y_mm, z_mm, d_mm``, ``nominal_d_mm``, ``px_per_mm``, ``phi`` and
        ``window_mm`` (the window rule in the true cell frame),
        ``homography`` (cell mm -> undistorted px), ``k1``,
        ``principal_px``, ``half_diagonal_px``, ``corners_px`` (the inner
        faces' bottom corners and their points at the top of the photo),
        ``view_top_mm`` (the view's top, given or not), and every setting.
    """
    if style not in RIG_STYLES:
        raise ValueError(f"style must be one of {RIG_STYLES}, got {style!r}")
    if not px_per_mm > 0:
        raise ValueError(f"px_per_mm must be > 0, got {px_per_mm}")
    x = np.asarray(x_mm, dtype=float).reshape(-1)
    n = x.size
    y = np.broadcast_to(np.asarray(y_mm, dtype=float), (n,)).copy()
    d = np.broadcast_to(np.asarray(d_mm, dtype=float), (n,)).copy()
    rng = np.random.default_rng(seed)
    z = (rng.uniform(0.0, gap_mm - d.mean(), n) if z_mm is None
         else np.broadcast_to(np.asarray(z_mm, dtype=float), (n,)).copy())
    s = float(px_per_mm)
    d_px = nominal_d_mm * s
    if blur_px is None:
        blur_px = 0.7 + 0.012 * d_px
    width = float(cell_width_mm)
    top = (float((y + 0.5 * d).max(initial=0.0) + headroom_mm) if view_top_mm is None
           else float(view_top_mm))

    # What the camera frames: the cell, its walls and frame, and table.
    frame_mm = 3.0
    xa, xb = -wall_mm - frame_mm - 3.0, width + wall_mm + frame_mm + 3.0
    ya, yb = top, -wall_mm - frame_mm - 2.5
    w_px = int(math.ceil((xb - xa) * s * 0.97))
    h_px = int(math.ceil((ya - yb) * s * 0.97))
    geom = {
        "px_per_mm": s, "rotation_deg": float(rotation_deg), "keystone_deg": float(keystone_deg),
        "k1": float(k1), "centre_mm": [0.5 * width, 0.5 * (ya + yb)],
        "pixel_pitch_um": float(pixel_pitch_um),
        # A random sub-pixel placement of the optical axis.
        "principal_px": [0.5 * (w_px - 1) + rng.uniform(-0.5, 0.5),
                         0.5 * (h_px - 1) + rng.uniform(-0.5, 0.5)],
        "half_diagonal_px": 0.5 * math.hypot(w_px, h_px),
    }
    geom["homography"] = _pose(geom).tolist()

    # The scene in cell mm, oversampled so the photo's pixels integrate it.
    over = 3 if d_px < 40 else 2
    q = s * over
    grid = (q, xa - 2.0, ya + 2.0)
    shape = (int(math.ceil((ya - yb + 4.0) * q)), int(math.ceil((xb - xa + 4.0) * q)))
    scene = (_TABLE[style] * (1.0 + 0.15 * _smooth_texture(rng, shape, 2.0 * q))).astype(
        np.float32)
    frame = _FRAME[style] * rng.uniform(0.9, 1.1)
    # The frame: a bar outside each wall and under the floor bar.
    _rect(scene, grid, -wall_mm - frame_mm, width + wall_mm + frame_mm,
          -wall_mm - frame_mm, ya + 10.0, frame)
    # The cell's interior, the walls, and the floor bar.
    _rect(scene, grid, -wall_mm, width + wall_mm, -wall_mm, ya + 10.0, _WALL[style])
    _rect(scene, grid, 0.0, width, 0.0, ya + 10.0, _PLATE[style])
    if glare:
        for x0 in (-wall_mm, width + 0.6 * wall_mm):
            # Polished outer faces catch the light, and a streak inside each
            # wall runs parallel to its inner face.
            _rect(scene, grid, x0, x0 + 0.4 * wall_mm, -wall_mm, ya + 10.0, 0.25, alpha=0.5)
        for x0 in (-0.35 * wall_mm, width + 0.25 * wall_mm):
            _rect(scene, grid, x0, x0 + 0.1 * wall_mm, -wall_mm, ya + 10.0, 0.95, alpha=0.45)
    # Clamps over the frame and the walls' outer part, two a side.
    for cy in rng.uniform(0.15, 0.75, 2) * top:
        for x0, x1 in ((-wall_mm - frame_mm - 1.5, -0.5 * wall_mm),
                       (width + 0.5 * wall_mm, width + wall_mm + frame_mm + 1.5)):
            _rect(scene, grid, x0, x1, cy, cy + 5.0, _CLAMP[style])
            bx = 0.5 * (x0 + x1)
            _rect(scene, grid, bx - 0.8, bx + 0.8, cy + 1.7, cy + 3.3, 0.85)

    look = _draw_beads(scene, grid, style, x, y, d, z, width, ya, rng, albedo_spread)
    if n_specks is None:
        n_specks = int((xb - xa) * (ya - yb) / 30.0)
    _specks(scene, grid, rng, n_specks, xa, xb, yb, ya, style)

    # Photograph: each photo pixel -> its point in the scene.
    cx_mm, cy_mm = _photo_grid_to_cell(geom, h_px, w_px)
    # Blur and the pixel's own area (a box of 1 px has sd 0.29 px), in the
    # oversampled scene's pixels; then each photo pixel reads the scene by
    # exact bilinear interpolation (cv2.remap rounds to 1/32 of a pixel).
    scene = cv2.GaussianBlur(scene, (0, 0), over * math.hypot(blur_px, 0.29))
    img = ndimage.map_coordinates(scene, [(grid[2] - cy_mm) * q - 0.5,
                                          (cx_mm - grid[1]) * q - 0.5],
                                  order=1, mode="nearest").astype(np.float64)
    rows, cols = np.mgrid[0:h_px, 0:w_px].astype(np.float64)
    if glare:
        _glare_lines(img, rng, blur_px, d_px)

    # Uneven light: a tilted plane and a fall-off from an off-centre spot.
    u = cols / w_px - 0.5
    v = rows / h_px - 0.5
    gu, gv = rng.uniform(-0.12, 0.12, 2)
    su, sv = rng.uniform(-0.3, 0.3, 2)
    img *= 1.0 + gu * u + gv * v - 0.25 * ((u - su) ** 2 + (v - sv) ** 2)
    if noise > 0:
        electrons = np.clip(img, 0, None) * _FULL_WELL_E
        draw = rng if noise_seed is None else np.random.default_rng(noise_seed)
        img = (electrons + noise * np.sqrt(electrons + _READ_NOISE_E ** 2)
               * draw.standard_normal(img.shape)) / _FULL_WELL_E
    image = np.clip(np.rint(img * 255), 0, 255).astype(np.uint8)
    if jpeg_quality is not None:
        _, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        image = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)

    x_px, y_px = cell_to_photo(geom, x, y)
    try:
        window = measurement_window(x, y, nominal_d_mm, width, margin_mm)
        phi = packing_fraction(x, y, nominal_d_mm, window)
    except ValueError:
        window, phi = None, float("nan")
    top_inner = min(top, ya)
    cx, cy = cell_to_photo(geom, np.array([0.0, width, 0.0, width]),
                           np.array([0.0, 0.0, top_inner, top_inner]))
    truth = dict(geom, style=style, seed=int(seed), cell_width_mm=width,
                 nominal_d_mm=float(nominal_d_mm), margin_mm=float(margin_mm),
                 wall_mm=float(wall_mm), blur_px=float(blur_px), noise=float(noise),
                 jpeg_quality=None if jpeg_quality is None else int(jpeg_quality),
                 noise_seed=None if noise_seed is None else int(noise_seed),
                 view_top_mm=top,
                 glare=bool(glare), n_specks=int(n_specks),
                 albedo_spread=float(albedo_spread), look=look,
                 image_shape=[h_px, w_px], window_mm=None if window is None else list(window),
                 phi=phi, n_beads=n, x_mm=x.tolist(), y_mm=y.tolist(), z_mm=z.tolist(),
                 d_mm=d.tolist(), x_px=np.asarray(x_px).tolist(),
                 y_px=np.asarray(y_px).tolist(),
                 corners_px=np.column_stack([cx, cy]).tolist())
    return image, truth


def _draw_beads(scene, grid, style, x, y, d, z, width, ya, rng, albedo_spread):
    # Paint the beads (far ones first) and, for the front light, their
    # shadows on the back plate; returns the look's settings.
    q, xa, yt = grid
    if style == "front":
        az = rng.uniform(0, 2 * math.pi)
        lamp = np.array([0.45 * math.cos(az), 0.45 * math.sin(az), 1.0])
        lamp /= np.linalg.norm(lamp)
        half = lamp + np.array([0.0, 0.0, 1.0])
        half /= np.linalg.norm(half)
        look = {"lamp": lamp.tolist(), "half": half.tolist(),
                "shininess": float(rng.uniform(25, 80)), "highlight": float(rng.uniform(0.4, 0.9)),
                "limb": float(rng.uniform(0.2, 0.8))}
        # Shadows: each bead's disc, offset away from the lamp by the
        # plate's distance behind the centres, soft and partial.
        reach = 0.45 / lamp[2]
        shadow = np.zeros_like(scene)
        for xi, yi, di in zip(x - lamp[0] * reach * d, y + lamp[1] * reach * d, d):
            _disc_alpha(shadow, grid, xi, yi, 0.5 * di, 1.0, mode="max")
        shadow = cv2.GaussianBlur(shadow, (0, 0), 0.1 * q)
        scene *= 1.0 - 0.6 * shadow
    elif style == "back":
        look = {"spot": float(rng.uniform(0.5, 0.85)), "spot_r": float(rng.uniform(0.15, 0.28)),
                "rim": float(rng.uniform(0.05, 0.2)), "parallax": float(rng.uniform(0.1, 0.25))}
    else:
        look = {"ring": float(rng.uniform(0.25, 0.5)), "ring_r": float(rng.uniform(0.6, 0.8)),
                "ring_w": float(rng.uniform(0.06, 0.12)), "limb": float(rng.uniform(0.3, 1.0))}
    albedo = np.clip(1.0 + albedo_spread * rng.standard_normal(x.size), 0.6, 1.4)
    # The back-light spot leans toward the camera's axis, more for beads
    # far from it (parallax through the glass).
    spot_x = -look.get("parallax", 0.0) * (x - 0.5 * width) / (0.5 * width)
    spot_y = look.get("parallax", 0.0) * (y - 0.5 * ya) / (0.5 * ya)
    for k in np.argsort(-z, kind="stable"):
        _disc_alpha(scene, grid, x[k], y[k], 0.5 * d[k], None, style=style, look=look,
                    albedo=albedo[k], spot=(spot_x[k], spot_y[k]))
    return look


def _disc_alpha(target, grid, xc, yc, r, value, mode="over", style=None, look=None,
                albedo=1.0, spot=(0.0, 0.0)):
    # Paint a disc of radius r (mm) at (xc, yc) (cell mm) with anti-aliased
    # edge: a constant `value` or a bead look; "max" keeps the larger cover.
    q, xa, yt = grid
    c0 = max(0, int((xc - r - xa) * q) - 1)
    c1 = min(target.shape[1], int((xc + r - xa) * q) + 2)
    r0 = max(0, int((yt - yc - r) * q) - 1)
    r1 = min(target.shape[0], int((yt - yc + r) * q) + 2)
    if c0 >= c1 or r0 >= r1:
        return
    u = ((np.arange(c0, c1) + 0.5) / q + xa - xc) / r
    v = ((np.arange(r0, r1) + 0.5) / q - (yt - yc)) / r
    uu, vv = np.meshgrid(u, v)
    rho2 = uu * uu + vv * vv
    cover = np.clip((1.0 - np.sqrt(rho2)) * r * q + 0.5, 0.0, 1.0)
    patch = target[r0:r1, c0:c1]
    if mode == "max":
        np.maximum(patch, cover, out=patch)
        return
    val = value if style is None else _bead_look(style, uu, vv, rho2, look, albedo, spot)
    patch *= 1.0 - cover
    patch += cover * val


def _glare_lines(img, rng, blur_px, d_px):
    # Two or three long, thin, faint reflections of strip lights on the
    # front plate, at random angles, drawn in the photo.
    h, w = img.shape
    cols = np.arange(w, dtype=np.float32)
    rows = np.arange(h, dtype=np.float32)
    for _ in range(int(rng.integers(2, 4))):
        angle = rng.uniform(0, math.pi)
        px, py = rng.uniform(0, w), rng.uniform(0, h)
        width = math.hypot(blur_px, rng.uniform(0.05, 0.2) * d_px)
        dist = ((np.cos(angle) / width) * (cols[None, :] - px)
                + (np.sin(angle) / width) * (rows[:, None] - py))
        img += rng.uniform(0.03, 0.08) * np.exp(np.float32(-0.5) * dist * dist)


def _photo_grid_to_cell(geom, h, w, step=8):
    # photo_to_cell for every pixel, computed exactly every `step` px and
    # interpolated bilinearly between (the map is smooth: over 8 px its
    # curvature moves a point by < 1e-4 px).
    gr = np.arange(0, h + step, step, dtype=float)
    gc = np.arange(0, w + step, step, dtype=float)
    mx, my = photo_to_cell(geom, *np.meshgrid(gc, gr))
    r, c = np.arange(h), np.arange(w)
    i, j = r // step, c // step
    ti, tj = (r % step / step)[:, None], (c % step / step)[None, :]
    out = []
    for m in (mx, my):
        top = m[i][:, j] * (1 - tj) + m[i][:, j + 1] * tj
        bottom = m[i + 1][:, j] * (1 - tj) + m[i + 1][:, j + 1] * tj
        out.append(top * (1 - ti) + bottom * ti)
    return out


def _specks(scene, grid, rng, count, xa, xb, yb, ya, style):
    # Dust on the front plate: small dark or bright blobs.
    shade = {"front": 0.6, "back": 0.1, "ring": 0.1}[style]
    for xs, ys, rs in zip(rng.uniform(xa, xb, count), rng.uniform(yb, ya, count),
                          rng.uniform(0.02, 0.08, count)):
        _disc_alpha(scene, grid, xs, ys, rs, shade)


def score_rig(x_mm, y_mm, truth, match_d=0.25):
    """Match detections to the truth in the cell's frame and score them.

    Parameters
    ----------
    x_mm, y_mm : (M,) array_like of float, [mm]
        Detected centres in the cell's frame.
    truth : dict
        From `render_rig`.
    match_d : float, [d]
        Largest distance of a match, in nominal bead diameters.

    Returns
    -------
    dict
        ``recall``, ``precision``, ``rms_d`` (rms distance of matched pairs
        in diameters), ``bias_d`` (mean detected - true, x and y, in d),
        ``n_true``, ``n_detected``, ``n_matched``.
    """
    tx, ty = np.asarray(truth["x_mm"]), np.asarray(truth["y_mm"])
    dx = np.asarray(x_mm, dtype=float).reshape(-1)
    dy = np.asarray(y_mm, dtype=float).reshape(-1)
    d = truth["nominal_d_mm"]
    pairs = []
    if dx.size and tx.size:
        dist, j = cKDTree(np.column_stack([dx, dy])).query(np.column_stack([tx, ty]))
        taken = set()
        for i in np.argsort(dist, kind="stable"):
            if dist[i] <= match_d * d and j[i] not in taken:
                taken.add(j[i])
                pairs.append((i, j[i]))
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
    ex = (dx[pairs[:, 1]] - tx[pairs[:, 0]]) / d
    ey = (dy[pairs[:, 1]] - ty[pairs[:, 0]]) / d
    return {
        "n_true": int(tx.size), "n_detected": int(dx.size), "n_matched": int(ex.size),
        "recall": ex.size / tx.size if tx.size else float("nan"),
        "precision": ex.size / dx.size if dx.size else float("nan"),
        "rms_d": float(np.sqrt(np.mean(ex ** 2 + ey ** 2))) if ex.size else float("nan"),
        "bias_d": [float(ex.mean()), float(ey.mean())] if ex.size else [float("nan")] * 2,
    }
