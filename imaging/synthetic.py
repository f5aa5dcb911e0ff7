"""Synthetic photos of a quasi-2D bead cell, with their ground truth.

Render any packing (positions and diameters in mm, y up from the cell floor)
as the camera would see it: px/mm, bead appearance (`STYLES`), optical blur,
an illumination gradient and vignetting, shot and read noise, 8- or 16-bit
output, the cell's side walls and floor, the free surface, dust on the front
plate and, for the ring-light look, JPEG compression. Every random choice
comes from ``seed``, so a photo is reproducible.

Public functions:

``render(x_mm, y_mm, d_mm, cell_width_mm, *, cell_height_mm=150.0, z_mm=None,
style="front", px_per_mm=26.0, bit_depth=8, seed=0, margin_mm=4.0,
nominal_d_mm=None, blur_px=None, noise=1.0, n_dust=None, gradient=0.12,
vignetting=0.15, jpeg_quality=None, border_mm=2.5, headroom_mm=5.0,
albedo_spread=0.04) -> (image, truth)``

``write_photo(path, image, truth, truth_path=None) -> Path`` (the truth file)

``dense_packing(n_beads, cell_width_mm, d_mm=1.0, *, gap_mm=None,
crystal_fraction=0.5, vacancy_fraction=0.02, seed=0) -> (x_mm, y_mm, z_mm)``
"""

import json
import math
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from ._raster import STYLE_IDS, paint_beads, paint_coverage
from ._window import measurement_window, packing_fraction

__all__ = ["STYLES", "dense_packing", "render", "score_detection", "write_photo"]

STYLES = tuple(STYLE_IDS)
"""Bead appearances: ``"front"`` front-lit shaded spheres with a highlight and
soft shadows on a dark back plate; ``"back"`` back-lit dark discs with a bright
central spot; ``"ring"`` a low-contrast ring-light look, JPEG-compressed."""

# Radiance of the empty cell (back plate), of the wall/floor frame and of dust
# specks, per style, in the same linear units as `_raster._shade`.
_BACKGROUND = {"front": 0.05, "back": 0.85, "ring": 0.38}
_FRAME = {"front": 0.32, "back": 0.03, "ring": 0.62}
_DUST = {"front": 0.55, "back": 0.10, "ring": 0.15}
# Lamp direction for the front light: near the camera, up and to the left, as
# a lamp beside the lens is in most set-ups (unit vector, image y down).
_LAMP = np.array([-0.20, -0.28, 1.0]) / np.linalg.norm([-0.20, -0.28, 1.0])
# Sensor: full well in photo-electrons at white, and read noise in electrons
# (a consumer-grade sensor at base ISO).
_FULL_WELL_E = 6000.0
_READ_NOISE_E = 8.0


def _as_array(value, n, name):
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def render(x_mm, y_mm, d_mm, cell_width_mm, *, cell_height_mm=150.0, z_mm=None,
           style="front", px_per_mm=26.0, bit_depth=8, seed=0, margin_mm=4.0,
           nominal_d_mm=None, blur_px=None, noise=1.0, n_dust=None, gradient=0.12,
           vignetting=0.15, jpeg_quality=None, border_mm=2.5, headroom_mm=5.0,
           albedo_spread=0.04):
    """Render a packing as a photo of the cell.

    Parameters
    ----------
    x_mm, y_mm : (N,) array_like of float, [mm]
        Bead centres; x from the left inner wall, y up from the cell floor.
    d_mm : float or (N,) array_like of float, [mm]
        Bead diameters.
    cell_width_mm : float, [mm]
        Distance between the inner walls.
    cell_height_mm : float, [mm]
        Height of the cell; the photo never extends above it.
    z_mm : (N,) array_like of float or None, [mm]
        Depth of each bead centre behind the front plate: larger is further
        back. Decides which bead hides which where projections overlap;
        random when None.
    style : {"front", "back", "ring"}
        Bead appearance, see `STYLES`.
    px_per_mm : float, [px/mm]
        Camera scale (20-100 px per 1 mm bead in practice).
    bit_depth : {8, 16}
        Output dtype uint8 or uint16.
    seed : int
        Seeds every random choice (noise, dust, depths, grid offset).
    margin_mm : float, [mm]
        Margin of the measuring window recorded in the truth.
    nominal_d_mm : float or None, [mm]
        Disc diameter phi is counted with (the paper's d = 1 mm); the mean
        of ``d_mm`` when None.
    blur_px : float or None, [px]
        Standard deviation of the Gaussian optical blur;
        ``0.8 + 0.01 * d_px`` when None.
    noise : float
        Scale of shot and read noise (0 for a noiseless photo).
    n_dust : int or None
        Dust specks on the front plate; one per 40 mm^2 of photo when None.
    gradient, vignetting : float
        Relative illumination drop across the photo (linear, left to right
        and top to bottom) and toward the corners (quadratic).
    jpeg_quality : int or None
        Compress through JPEG at this quality; 80 for ``"ring"``, none
        otherwise, when None.
    border_mm, headroom_mm : float, [mm]
        Frame visible outside the walls and below the floor, and empty cell
        visible above the highest bead.
    albedo_spread : float
        Relative standard deviation of the beads' brightness (beads of one
        batch differ by a few percent).

    Returns
    -------
    image : (H, W) uint8 or uint16 ndarray
        The photo; x = column, y = row, pixel (0, 0) centred at the origin.
    truth : dict
        JSON-ready ground truth: ``x_px, y_px, x_mm, y_mm, z_mm, d_mm``
        (lists), ``px_per_mm``, ``cell_left_px``, ``cell_right_px``,
        ``floor_px`` (inner wall and floor edges, px), ``window_mm``
        (xmin, xmax, ymin, ymax), ``phi`` (with ``nominal_d_mm`` discs),
        and every rendering setting.
    """
    if style not in STYLE_IDS:
        raise ValueError(f"style must be one of {STYLES}, got {style!r}")
    if bit_depth not in (8, 16):
        raise ValueError(f"bit_depth must be 8 or 16, got {bit_depth}")
    if not px_per_mm > 0:
        raise ValueError(f"px_per_mm must be > 0, got {px_per_mm}")
    if jpeg_quality is None and style == "ring":
        jpeg_quality = 80
    if jpeg_quality is not None and bit_depth != 8:
        raise ValueError("JPEG output is 8-bit only: pass bit_depth=8")
    x = np.asarray(x_mm, dtype=float).reshape(-1)
    n = x.size
    y = _as_array(y_mm, n, "y_mm")
    d = _as_array(d_mm, n, "d_mm")
    rng = np.random.default_rng(seed)
    gap_depth = 0.15 * float(np.mean(d)) if n else 0.0
    z = rng.uniform(0.0, gap_depth, n) if z_mm is None else _as_array(z_mm, n, "z_mm")
    # The mean of what was given (a scalar d_mm serves an empty packing too).
    nominal = float(np.mean(d_mm)) if nominal_d_mm is None else float(nominal_d_mm)
    s = float(px_per_mm)
    d_px = nominal * s
    if blur_px is None:
        blur_px = 0.8 + 0.01 * d_px

    top_mm = min(cell_height_mm, (y + 0.5 * d).max(initial=0.0) + headroom_mm)
    # A random sub-pixel offset of the cell on the sensor, so walls and beads
    # fall at every phase of the pixel grid.
    offset = rng.uniform(0.0, 1.0, 2)
    left_px = border_mm * s + offset[0]
    floor_px = top_mm * s + offset[1]
    width = int(math.ceil(left_px + (cell_width_mm + border_mm) * s))
    height = int(math.ceil(floor_px + border_mm * s))
    right_px = left_px + cell_width_mm * s

    cols = np.arange(width, dtype=float)
    rows = np.arange(height, dtype=float)
    # Fraction of each pixel inside the cell, exact for axis-aligned edges.
    fx = np.clip(cols + 0.5 - left_px, 0, 1) - np.clip(cols + 0.5 - right_px, 0, 1)
    fy = np.clip(floor_px - (rows - 0.5), 0, 1)
    interior = fy[:, None] * fx[None, :]
    frame = _FRAME[style] * (1.0 + 0.04 * _smooth_noise(rng, (height, width), 3.0 * d_px))
    img = interior * _BACKGROUND[style] + (1.0 - interior) * frame

    xs = left_px + x * s
    ys = floor_px - y * s
    radius = 0.5 * d * s
    ss = 4 if d_px < 40 else 3
    if style == "front":
        # Beads shade the back plate behind them, away from the lamp.
        shadow = np.zeros((height, width))
        # Offset ~0.1 d down-right: the plate is ~0.3 d behind the bead centres.
        reach = 0.3 * d_px / _LAMP[2]
        paint_coverage(shadow, xs - _LAMP[0] * reach, ys - _LAMP[1] * reach, radius, 2)
        shadow = cv2.GaussianBlur(shadow, (0, 0), 0.12 * d_px)
        img *= 1.0 - 0.7 * shadow * interior
    order = np.argsort(-z, kind="stable").astype(np.int64)
    albedo = np.clip(1.0 + albedo_spread * rng.standard_normal(n), 0.5, 1.5)
    paint_beads(img, xs, ys, radius, albedo, order, STYLE_IDS[style], *_LAMP, ss)

    if n_dust is None:
        n_dust = int(width * height / (40.0 * s * s))
    if n_dust > 0:
        dust = np.zeros((height, width))
        paint_coverage(dust, rng.uniform(0, width, n_dust), rng.uniform(0, height, n_dust),
                       rng.uniform(0.03, 0.12, n_dust) * d_px, 2)
        # Dust sits on the front plate, a little out of focus.
        dust = cv2.GaussianBlur(dust, (0, 0), blur_px + 0.5)
        img = img * (1.0 - 0.8 * dust) + 0.8 * dust * _DUST[style]
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)

    u = cols / max(width - 1, 1) - 0.5
    v = rows / max(height - 1, 1) - 0.5
    light = (1.0 - gradient * (u[None, :] + v[:, None] + 1.0) / 2.0
             - vignetting * 2.0 * (u[None, :] ** 2 + v[:, None] ** 2))
    img = img * light
    if noise > 0:
        electrons = np.clip(img, 0, None) * _FULL_WELL_E
        sigma = noise * np.sqrt(electrons + _READ_NOISE_E ** 2)
        img = (electrons + sigma * rng.standard_normal(img.shape)) / _FULL_WELL_E
    top = 255 if bit_depth == 8 else 65535
    image = np.clip(np.rint(img * top), 0, top).astype(np.uint8 if bit_depth == 8 else np.uint16)
    if jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        image = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)

    try:
        window = measurement_window(x, y, nominal, cell_width_mm, margin_mm)
        phi = packing_fraction(x, y, nominal, window)
    except ValueError:
        # Too few beads for a window (a test scene, a nearly empty cell).
        window, phi = None, float("nan")
    truth = {
        "style": style, "seed": int(seed), "px_per_mm": s, "bit_depth": bit_depth,
        "blur_px": float(blur_px), "noise": float(noise), "n_dust": int(n_dust),
        "gradient": float(gradient), "vignetting": float(vignetting),
        "albedo_spread": float(albedo_spread),
        "jpeg_quality": None if jpeg_quality is None else int(jpeg_quality),
        "cell_width_mm": float(cell_width_mm), "cell_height_mm": float(cell_height_mm),
        "cell_left_px": float(left_px), "cell_right_px": float(right_px),
        "floor_px": float(floor_px), "image_shape": [height, width],
        "nominal_d_mm": nominal, "margin_mm": float(margin_mm),
        "window_mm": None if window is None else list(window), "phi": phi,
        "n_beads": n,
        "x_mm": x.tolist(), "y_mm": y.tolist(), "z_mm": z.tolist(), "d_mm": d.tolist(),
        "x_px": xs.tolist(), "y_px": ys.tolist(),
    }
    return image, truth


def _smooth_noise(rng, shape, scale_px):
    # Zero-mean, unit-ish amplitude texture with features about scale_px wide.
    small = (max(2, int(shape[0] / scale_px) + 2), max(2, int(shape[1] / scale_px) + 2))
    coarse = rng.standard_normal(small)
    return cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def write_photo(path, image, truth, truth_path=None):
    """Write a rendered photo and its ground truth.

    Parameters
    ----------
    path : path-like
        The photo; the extension picks the format (``.png``, ``.tif``,
        ``.tiff``, ``.jpg``, ``.jpeg``). 16-bit images need PNG or TIFF.
    image : (H, W) uint8 or uint16 ndarray
        From `render`.
    truth : dict
        From `render`, or from `imaging.synthetic_rig.render_rig`, whose
        camera's lens is then written into PNG and JPEG files as a camera
        writes it, in EXIF tags (`imaging.synthetic_rig.stated_lens`).
    truth_path : path-like or None
        Where to write the truth (JSON); ``<photo stem>.truth.json`` beside
        the photo when None.

    Returns
    -------
    truth_path : Path
        The JSON file written.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    params = []
    if suffix in (".jpg", ".jpeg"):
        if image.dtype != np.uint8:
            raise ValueError(f"{path}: JPEG holds 8-bit images only, got {image.dtype}")
        # Re-encoding at the quality it was rendered with changes little.
        params = [cv2.IMWRITE_JPEG_QUALITY, int(truth.get("jpeg_quality") or 95)]
    elif suffix not in (".png", ".tif", ".tiff"):
        raise ValueError(f"{path}: unsupported photo format {suffix!r}, "
                         "expected .png, .tif, .tiff, .jpg or .jpeg")
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(suffix, image, params)
    if not ok:
        raise OSError(f"{path}: could not encode the photo")
    data = buf.tobytes()
    if "pixel_pitch_um" in truth and suffix not in (".tif", ".tiff"):
        data = _with_exif(data, suffix, _lens_exif(truth, image.shape))
    path.write_bytes(data)
    truth_path = path.with_name(path.stem + ".truth.json") if truth_path is None else Path(truth_path)
    truth_path.write_text(json.dumps(truth))
    return truth_path


def _lens_exif(truth, shape):
    # The EXIF block (TIFF-structured, with its "Exif\0\0" header) a camera
    # writes: FocalLength, FocalPlaneX/YResolution in px per cm, the
    # photo's size.
    from PIL import Image
    from PIL.ExifTags import IFD, Base

    from .synthetic_rig import stated_lens

    focal, pitch_mm = stated_lens(truth)
    exif = Image.Exif()
    exif.get_ifd(IFD.Exif).update({
        Base.FocalLength: focal, Base.FocalPlaneXResolution: 10.0 / pitch_mm,
        Base.FocalPlaneYResolution: 10.0 / pitch_mm, Base.FocalPlaneResolutionUnit: 3,
        Base.ExifImageWidth: int(shape[1]), Base.ExifImageHeight: int(shape[0])})
    return exif.tobytes()


def _with_exif(data, suffix, exif):
    # JPEG: an APP1 segment right after the start of image. PNG: an eXIf
    # chunk (the TIFF structure without the "Exif\0\0" header) after IHDR.
    if suffix in (".jpg", ".jpeg"):
        return data[:2] + b"\xff\xe1" + struct.pack(">H", len(exif) + 2) + exif + data[2:]
    tiff = exif[6:] if exif.startswith(b"Exif\0\0") else exif
    chunk = b"eXIf" + tiff
    ihdr_end = 8 + 4 + 4 + 13 + 4
    return (data[:ihdr_end] + struct.pack(">I", len(tiff)) + chunk
            + struct.pack(">I", zlib.crc32(chunk)) + data[ihdr_end:])


def dense_packing(n_beads, cell_width_mm, d_mm=1.0, *, gap_mm=None, crystal_fraction=0.5,
                  vacancy_fraction=0.02, seed=0):
    """A dense, settled-looking packing of beads in the cell, without the DEM.

    The lower ``crystal_fraction`` of the beads start on a triangular lattice
    with vacancies, the rest are dropped at random above; gravity steps and
    overlap removal then settle everything. Beads sit at random depths in a
    gap of ``gap_mm``, and two beads may approach to the distance at which
    their depth difference lets them pass, so projections overlap as in the
    real cell (up to ``1 - sqrt(1 - (gap/d - 1)^2)`` d: 0.011 d for the lab's
    1.15 d gap, 0.10 d for a 1.44 d stress case).

    Parameters
    ----------
    n_beads : int
        Number of beads.
    cell_width_mm : float, [mm]
        Distance between the inner walls.
    d_mm : float, [mm]
        Bead diameter.
    gap_mm : float or None, [mm]
        Distance between front and back plates; 1.15 d when None.
    crystal_fraction : float
        Fraction of beads started on the lattice (0 for fully random).
    vacancy_fraction : float
        Fraction of lattice sites left empty.
    seed : int
        Seeds the packing.

    Returns
    -------
    x_mm, y_mm, z_mm : (n_beads,) float ndarray, [mm]
        Centres (y up from the floor) and depths behind the front plate.
    """
    rng = np.random.default_rng(seed)
    gap = 1.15 * d_mm if gap_mm is None else float(gap_mm)
    if gap < d_mm:
        raise ValueError(f"gap_mm must be at least d_mm ({d_mm}), got {gap}")
    if cell_width_mm < 2 * d_mm:
        raise ValueError(f"cell_width_mm must hold two beads, got {cell_width_mm}")
    r = 0.5 * d_mm
    n_crystal = int(round(n_beads * crystal_fraction))
    sites = []
    row = 0
    per_row = int(cell_width_mm / (1.002 * d_mm))
    while len(sites) < n_crystal * (1 + vacancy_fraction) + per_row:
        shift = 0.0 if row % 2 == 0 else 0.5 * d_mm
        for k in range(per_row - (row % 2)):
            sites.append((r + shift + k * d_mm * 1.002, r + row * d_mm * math.sqrt(3) / 2 * 1.002))
        row += 1
    sites = np.array(sites)
    keep = rng.random(len(sites)) >= vacancy_fraction
    sites = sites[keep][:n_crystal]
    n_loose = n_beads - len(sites)
    top = sites[:, 1].max() + d_mm if len(sites) else r
    # Dropped overlapping and dense, so the fall to settle is short.
    area_per_bead = 1.0 * d_mm * d_mm
    loose_height = n_loose * area_per_bead / cell_width_mm
    loose = np.column_stack([rng.uniform(r, cell_width_mm - r, n_loose),
                             top + rng.uniform(0, loose_height, n_loose)])
    pos = np.vstack([sites + rng.normal(0, 0.01 * d_mm, sites.shape), loose])
    z = rng.uniform(r, gap - r, n_beads) if gap > d_mm else np.full(n_beads, r)
    _settle(pos, z, d_mm, cell_width_mm, rng)
    _land(pos, z, d_mm)
    return pos[:, 0].copy(), pos[:, 1].copy(), z - r


# Gap to every other bead beyond which a bead the settling left is in mid-air
# and falls the rest of the way, [d]: the fall slows to nothing by the last
# step, and one bead in 800 was left more than that from every other (68 of
# 54000 in 60 packings of 900; six of them 1.07-1.5 d from every other in
# projection, touching nothing in a photo either). Below 0.01 d (half a
# pixel at 48 px per bead) a gap is not seen.
LANDING_GAP_D = 0.01


def _land(pos, z, d):
    # Each bead touching nothing (a gap over LANDING_GAP_D to every other
    # bead, off the floor) falls straight down onto the first bead or the
    # floor in its way, lowest first, so a bead lands on beads that have.
    r = 0.5 * d
    centres = np.column_stack([pos, z])
    gap = cKDTree(centres).query(centres, 2)[0][:, 1] - d
    falling = (gap > LANDING_GAP_D * d) & (pos[:, 1] > r + LANDING_GAP_D * d)
    order = np.argsort(pos[:, 1], kind="stable")
    for i in order[falling[order]]:
        dz = z - z[i]
        allowed2 = d * d - dz * dz
        dx = pos[:, 0] - pos[i, 0]
        below = (pos[:, 1] < pos[i, 1]) & (dx * dx < allowed2)
        below[i] = False
        rest = pos[below, 1] + np.sqrt(allowed2[below] - dx[below] ** 2)
        pos[i, 1] = max(r, float(rest.max())) if rest.size else r


def _settle(pos, z, d, width, rng, steps=200, sweeps=4, final_steps=40):
    # Position-based settling: a small fall, then Gauss-Seidel projection of
    # every close pair to its allowed distance (pairs taken bottom-up, so a
    # correction travels up the whole bed in one sweep) and of every bead
    # into the cell; the last steps only remove what overlap is left.
    for step in range(steps + final_steps):
        if step < steps:
            pos[:, 1] -= 0.06 * d * (1.0 - step / steps)
            pos[:, 0] += rng.normal(0, 0.002 * d, len(pos))
            np.clip(pos[:, 0], 0.5 * d, width - 0.5 * d, out=pos[:, 0])
            np.maximum(pos[:, 1], 0.5 * d, out=pos[:, 1])
        pairs = cKDTree(pos).query_pairs(1.2 * d, output_type="ndarray")
        if len(pairs) == 0:
            continue
        order = np.argsort(pos[pairs[:, 0], 1] + pos[pairs[:, 1], 1], kind="stable")
        pairs = np.ascontiguousarray(pairs[order], dtype=np.int64)
        _project_pairs(pos, z, pairs, d, width, sweeps if step < steps else 4 * sweeps)


@njit(cache=True)
def _project_pairs(pos, z, pairs, d, width, sweeps):
    r = 0.5 * d
    for _ in range(sweeps):
        for k in range(pairs.shape[0]):
            i = pairs[k, 0]
            j = pairs[k, 1]
            dz = z[i] - z[j]
            allowed = math.sqrt(max(d * d - dz * dz, 0.0))
            sx = pos[i, 0] - pos[j, 0]
            sy = pos[i, 1] - pos[j, 1]
            dist = math.sqrt(sx * sx + sy * sy)
            if dist >= allowed or dist == 0.0:
                continue
            # The lower bead of a stacked pair rests on what is below it (pairs
            # come bottom-up), so the upper one takes the whole correction.
            wi = 0.5
            if abs(sy) > 0.3 * dist:
                wi = 1.0 if sy > 0.0 else 0.0
            f = (allowed - dist) / dist
            pos[i, 0] += wi * f * sx
            pos[i, 1] += wi * f * sy
            pos[j, 0] -= (1.0 - wi) * f * sx
            pos[j, 1] -= (1.0 - wi) * f * sy
            for b in (i, j):
                pos[b, 0] = min(max(pos[b, 0], r), width - r)
                pos[b, 1] = max(pos[b, 1], r)


def score_detection(x_px, y_px, truth, match_d=0.25):
    """Match detected centroids to the ground truth and score them.

    Each true bead is matched to its nearest detection, one to one, when
    they lie within ``match_d`` bead diameters.

    Parameters
    ----------
    x_px, y_px : (M,) array_like of float, [px]
        Detected centroids.
    truth : dict
        From `render`.
    match_d : float, [d]
        Largest distance of a match.

    Returns
    -------
    score : dict
        ``recall`` and ``precision`` (matched / true, matched / detected),
        ``rms_px`` and ``rms_d`` (root mean square distance of matched
        pairs, px and bead diameters), ``bias_px`` (mean detected - true,
        x and y), ``n_true``, ``n_detected``, ``n_matched``.
    """
    tx = np.asarray(truth["x_px"], dtype=float)
    ty = np.asarray(truth["y_px"], dtype=float)
    dx = np.asarray(x_px, dtype=float).reshape(-1)
    dy = np.asarray(y_px, dtype=float).reshape(-1)
    d_px = truth["nominal_d_mm"] * truth["px_per_mm"]
    matched_t, matched_d = [], []
    if dx.size and tx.size:
        dist, j = cKDTree(np.column_stack([dx, dy])).query(np.column_stack([tx, ty]))
        taken = set()
        for i in np.argsort(dist, kind="stable"):
            if dist[i] <= match_d * d_px and j[i] not in taken:
                taken.add(j[i])
                matched_t.append(i)
                matched_d.append(j[i])
    matched_t = np.asarray(matched_t, dtype=int)
    matched_d = np.asarray(matched_d, dtype=int)
    ex = dx[matched_d] - tx[matched_t]
    ey = dy[matched_d] - ty[matched_t]
    rms = float(np.sqrt(np.mean(ex ** 2 + ey ** 2))) if ex.size else float("nan")
    return {
        "n_true": int(tx.size), "n_detected": int(dx.size), "n_matched": int(ex.size),
        "recall": ex.size / tx.size if tx.size else float("nan"),
        "precision": ex.size / dx.size if dx.size else float("nan"),
        "rms_px": rms, "rms_d": rms / d_px,
        "bias_px": [float(ex.mean()), float(ey.mean())] if ex.size else [float("nan")] * 2,
    }
