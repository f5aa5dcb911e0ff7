"""A lens's nominal focal length: what pins a keystone's foreshortening without a calibration.

The walls and floor fix the photo -> cell map up to one number when the
camera is tilted about the horizontal axis (a keystone): the walls'
convergence gives ``tan(tilt) / f``, and the heights are foreshortened by
``1 - cos(tilt)``, which needs the pinhole's focal length ``f`` to read. A
lab's photos carry it: a camera writes its lens's focal length and its
sensor's pixel pitch into the EXIF tags of every JPEG (and of PNGs that keep
them), and a machine-vision camera's are on its data sheet (``run.toml``
``camera.focal_length_mm`` and ``camera.pixel_pitch_um``). The foreshortening
depends on ``f`` only as ``tilt * sin(tilt) * df / f``: a nominal focal
length 5% off moves it by 6e-5 at 2 degrees.

A lens focused on the cell images it at ``F (1 + m)`` behind it, ``F`` the
focal length, ``m`` the magnification (the pixel pitch times the px/mm the
walls give): the pinhole's focal length in px is ``F (1 + m) / pitch``, 10%
more than ``F / pitch`` for a 1 mm bead 26 px across on 4 um pixels.

``read_lens(path, shape) -> Lens or None`` reads the EXIF tags;
``Lens.focal_px(px_per_mm)`` gives the pinhole's focal length.
"""

import math
from dataclasses import dataclass
from pathlib import Path

__all__ = ["LENS_REL_ERR", "Lens", "read_lens"]

# One-sigma relative error of a lens's nominal focal length: makers state it
# to +-5%, and cameras write it rounded to 1 mm (2% of a 24 mm lens).
LENS_REL_ERR = 0.05
# The diagonal of a 35 mm film frame (36 x 24 mm), [mm]: what EXIF's
# FocalLengthIn35mmFilm is scaled to.
FILM_DIAGONAL_MM = math.hypot(36.0, 24.0)
# FocalPlaneResolutionUnit -> mm: inch (the standard's default), cm, and the
# mm and um some cameras write.
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}


@dataclass(frozen=True)
class Lens:
    """A lens's focal length and the photo's pixel pitch, as the camera states them.

    Attributes
    ----------
    focal_length_mm : float, [mm]
        The lens's focal length ``F`` (> 0).
    pixel_pitch_mm : float, [mm]
        The photo's pixels on the sensor (> 0): a photo scaled down from the
        sensor's size has coarser ones.
    rel_err : float
        One-sigma relative uncertainty of the pinhole's focal length.
    source : str
        Where it was read, for the diagnostics.
    """

    focal_length_mm: float
    pixel_pitch_mm: float
    rel_err: float = LENS_REL_ERR
    source: str = "run.toml"

    def __post_init__(self):
        for name in ("focal_length_mm", "pixel_pitch_mm"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a number > 0 mm, got {value!r}")
        if not (math.isfinite(self.rel_err) and 0 <= self.rel_err < 1):
            raise ValueError(f"rel_err must be in [0, 1), got {self.rel_err!r}")

    def focal_px(self, px_per_mm):
        """The pinhole's focal length [px] with the lens focused on the cell.

        Parameters
        ----------
        px_per_mm : float, [px/mm]
            The cell's scale in the photo (its magnification is this times
            the pixel pitch).
        """
        magnification = px_per_mm * self.pixel_pitch_mm
        return self.focal_length_mm * (1.0 + magnification) / self.pixel_pitch_mm


def _number(value):
    try:
        number = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return number if math.isfinite(number) and number > 0 else None


def read_lens(path, shape):
    """The lens a photo's EXIF tags state, or None where they do not state one.

    Parameters
    ----------
    path : path-like
        A JPEG, PNG or TIFF file (frames of stacks and videos carry none).
    shape : tuple of 2 int, [px]
        The photo's (height, width) as loaded, checked against the frame
        the camera wrote (PixelXDimension, PixelYDimension).

    Returns
    -------
    Lens or None
        None without a FocalLength (0 is a camera's "unknown", as a manual
        lens leaves it), or without a FocalPlaneXResolution or a
        FocalLengthIn35mmFilm to give the pitch, or when the photo is not
        the frame the camera wrote: scaled, its pixels are not the
        sensor's, and a scaling cannot be told from a cut of the same shape
        (a focal length read 4 times short would leave a 2-degree keystone's
        foreshortening 6e-4 uncorrected, said to 2e-5).
    """
    from PIL import Image, UnidentifiedImageError
    from PIL.ExifTags import IFD, Base

    try:
        with Image.open(Path(path)) as image:
            tags = image.getexif().get_ifd(IFD.Exif)
    except (OSError, UnidentifiedImageError, SyntaxError, ValueError):
        return None
    focal = _number(tags.get(Base.FocalLength))
    # PixelX/YDimension, which Pillow names ExifImageWidth and ExifImageHeight.
    stored = (_number(tags.get(Base.ExifImageHeight)), _number(tags.get(Base.ExifImageWidth)))
    if focal is None or (None not in stored and sorted(stored) != sorted(shape)):
        return None
    rel_err = LENS_REL_ERR
    resolution = _number(tags.get(Base.FocalPlaneXResolution))
    unit = _UNIT_MM.get(tags.get(Base.FocalPlaneResolutionUnit, 2))
    if resolution is not None and unit is not None:
        pitch = unit / resolution
        source = "EXIF FocalLength, FocalPlaneXResolution"
    else:
        focal_35 = _number(tags.get(Base.FocalLengthIn35mmFilm))
        if focal_35 is None:
            return None
        # The 35 mm equivalent scales the focal length by the sensor's
        # crop, F35 / F: the photo's diagonal is the film's over that crop.
        pitch = FILM_DIAGONAL_MM * focal / focal_35 / math.hypot(*shape)
        # F35 is written as whole mm.
        rel_err = math.hypot(LENS_REL_ERR, 0.5 / focal_35)
        source = "EXIF FocalLength, FocalLengthIn35mmFilm"
    return Lens(focal_length_mm=focal, pixel_pitch_mm=pitch, rel_err=rel_err,
                source=f"{source} of {Path(path).name}")
