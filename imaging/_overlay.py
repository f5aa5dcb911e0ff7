"""An overlay picture a person can check at a glance: beads, window, cell."""

import os
from pathlib import Path

import cv2
import numpy as np

from ._load import to_grey

__all__ = ["draw_overlay", "write_overlay"]

# cv2 drawing takes fixed-point coordinates with this many fractional bits,
# so circles sit at the subpixel centroid, not the nearest pixel.
_SHIFT = 4


def draw_overlay(image, result, max_width=1600):
    """Draw the detection over the photo.

    Green circles: beads found (1 bead diameter, centred on the centroid);
    red rectangle: the window; blue lines: inner walls and floor; the header
    line gives phi, the bead count and the scale.

    Parameters
    ----------
    image : (H, W) ndarray
        The photo (any dtype `to_grey` takes).
    result : PhotoResult
        From `process_image`.
    max_width : int, [px]
        The overlay is shrunk to at most this width.

    Returns
    -------
    overlay : (h, w, 3) uint8 ndarray
        BGR picture.
    """
    grey = to_grey(image)
    h, w = grey.shape
    zoom = min(1.0, max_width / w)
    small = cv2.resize(grey, (max(1, round(w * zoom)), max(1, round(h * zoom))),
                       interpolation=cv2.INTER_AREA) if zoom < 1 else grey
    lo, hi = np.percentile(small, [0.5, 99.5])
    grey8 = np.clip((small - lo) / max(hi - lo, 1e-6) * 255, 0, 255).astype(np.uint8)
    out = cv2.cvtColor(grey8, cv2.COLOR_GRAY2BGR)
    unit = 1 << _SHIFT

    def fixed(v):
        # Pixel-centre convention is kept under zoom: centre (0,0) -> (0,0).
        return int(round(((v + 0.5) * zoom - 0.5) * unit))

    diag = result.diagnostics
    scale = result.px_per_mm
    thick = max(1, round(2 * zoom))
    if result.status != "error":
        r = int(round(0.5 * scale * zoom * unit))
        for x, y in zip(result.x_px, result.y_px):
            cv2.circle(out, (fixed(x), fixed(y)), r, (60, 220, 60), thick, cv2.LINE_AA, _SHIFT)
            cv2.circle(out, (fixed(x), fixed(y)), max(unit, r // 12), (40, 40, 255), -1,
                       cv2.LINE_AA, _SHIFT)
        for name, colour, width in (("window", (0, 0, 255), thick + 1),
                                    ("faces", (255, 120, 0), thick)):
            line = np.array([[fixed(x), fixed(y)] for x, y in diag["outline_px"][name]],
                            dtype=np.int32)
            cv2.polylines(out, [line], name == "window", colour, width, cv2.LINE_AA, _SHIFT)
        text = f"phi {result.phi:.4f}   {result.n_beads} beads   {scale:.2f} px/mm"
        if result.status == "warning":
            text = "WARNING: " + text
    else:
        text = "ERROR: " + result.error[-120:]
    size = max(0.4, out.shape[1] / 1400)
    cv2.putText(out, text, (8, int(28 * size) + 4), cv2.FONT_HERSHEY_SIMPLEX, size,
                (0, 0, 0), 4, cv2.LINE_AA)
    cv2.putText(out, text, (8, int(28 * size) + 4), cv2.FONT_HERSHEY_SIMPLEX, size,
                (0, 255, 255), 1, cv2.LINE_AA)
    return out


def write_overlay(path, image, result, max_width=1600):
    """Write `draw_overlay` as a PNG, atomically (temp file, then rename).

    Parameters
    ----------
    path : path-like
        The PNG to write.
    image, result, max_width
        See `draw_overlay`.

    Returns
    -------
    path : Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(".png", draw_overlay(image, result, max_width))
    if not ok:
        raise OSError(f"{path}: could not encode the overlay")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(buf.tobytes())
    os.replace(tmp, path)
    return path
