"""Reading photos: PNG, TIFF (8/16-bit), JPEG; colour to grey; EXIF orientation applied.

Also one frame of a multi-page TIFF stack (tifffile) or of a video
(imageio with PyAV), addressed as ``<file>#<index>`` (see `acquisition.Frame`).
"""

from pathlib import Path

import cv2
import numpy as np

from acquisition import STACK_SUFFIXES, frame_address

__all__ = ["PhotoError", "load_photo", "to_grey"]


class PhotoError(ValueError):
    """A photo that cannot be used: unreadable, empty, or without a cell.

    The message says which photo and why; `tapbed process` records it in the
    photo's row of ``phi.csv`` and goes on with the next photo.
    """


def to_grey(image):
    """Grey image as float32 in [0, 1] from any 8/16-bit grey or colour array.

    Parameters
    ----------
    image : (H, W) or (H, W, 3|4) uint8 or uint16 ndarray
        Colour channels in OpenCV order (BGR[A]); float input is taken as
        already in [0, 1].

    Returns
    -------
    grey : (H, W) float32 ndarray
        Luma (Rec. 601 weights), 0 black to 1 white.
    """
    image = np.asarray(image)
    if image.dtype == np.uint8:
        scale = 1.0 / 255.0
    elif image.dtype == np.uint16:
        scale = 1.0 / 65535.0
    elif np.issubdtype(image.dtype, np.floating):
        scale = 1.0
    else:
        raise PhotoError(f"unsupported pixel type {image.dtype}, expected 8- or 16-bit")
    grey = image.astype(np.float32) * np.float32(scale)
    if grey.ndim == 3:
        if grey.shape[2] not in (3, 4):
            raise PhotoError(f"unsupported channel count {grey.shape[2]}, expected 1, 3 or 4")
        b, g, r = grey[..., 0], grey[..., 1], grey[..., 2]
        grey = 0.114 * b + 0.587 * g + 0.299 * r
    elif grey.ndim != 2:
        raise PhotoError(f"expected a 2-D image, got shape {image.shape}")
    return np.ascontiguousarray(grey, dtype=np.float32)


def load_photo(path):
    """Read a photo as a grey float32 image in [0, 1].

    Parameters
    ----------
    path : path-like or acquisition.Frame
        PNG, TIFF (8- or 16-bit) or JPEG file. An EXIF orientation tag (any
        of its eight values) is applied, so the image is upright as every
        viewer shows it and (H, W) are the displayed height and width.
        Or one frame, ``<file>#<index>`` (index 0 first): a page of a TIFF
        stack (8 or 16 bit) or a frame of a video (mp4, avi, mkv, mov).

    Returns
    -------
    grey : (H, W) float32 ndarray
    bit_depth : int
        8 or 16, as stored.

    Raises
    ------
    PhotoError
        If the file is missing, corrupt or of an unsupported kind.
    """
    address = frame_address(path)
    if address is not None:
        image = _read_frame(*address)
    else:
        path = Path(path)
        image = _read_still(path)
    if min(image.shape[:2]) < 16:
        raise PhotoError(f"{path}: image is {image.shape[1]}x{image.shape[0]} px, too small")
    try:
        grey = to_grey(image)
    except PhotoError as err:
        raise PhotoError(f"{path}: {err}") from None
    return grey, 16 if image.dtype == np.uint16 else 8


def _read_still(path):
    if not path.is_file():
        raise PhotoError(f"{path}: no such photo")
    data = np.fromfile(path, dtype=np.uint8)
    # IMREAD_UNCHANGED would ignore the EXIF orientation; these flags keep the
    # bit depth and the channels a grey conversion needs (alpha is not one)
    # and apply the orientation.
    flags = cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR
    image = cv2.imdecode(data, flags) if data.size else None
    if image is None:
        raise PhotoError(f"{path}: not a readable PNG, TIFF or JPEG image (corrupt or empty file)")
    return image


def _read_frame(container, index):
    """Page or frame ``index`` of a TIFF stack or a video, grey or BGR as `to_grey` takes it."""
    where = f"{container}#{index}"
    if not container.is_file():
        raise PhotoError(f"{where}: no such file {container}")
    if container.suffix.lower() in STACK_SUFFIXES:
        import tifffile

        try:
            with tifffile.TiffFile(container) as tif:
                if index >= len(tif.pages):
                    raise PhotoError(f"{where}: the stack has {len(tif.pages)} pages")
                image = tif.pages[index].asarray()
        except (OSError, ValueError, tifffile.TiffFileError) as err:
            raise PhotoError(f"{where}: not a readable TIFF stack ({err})") from None
        # tifffile gives colour as RGB[A]; to_grey takes OpenCV's BGR[A].
        return image[..., [2, 1, 0, *range(3, image.shape[2])]] if image.ndim == 3 else image
    import av
    import imageio.v3 as iio

    try:
        with iio.imopen(container, "r", plugin="pyav") as video:
            source = str(video.metadata().get("video_format", ""))
            # A grey video is read as grey, sample for sample, not through RGB.
            fmt = ("gray16le" if "16" in source else "gray") if source.startswith("gray") \
                else "bgr24"
            return video.read(index=index, format=fmt)
    except (OSError, ValueError, IndexError, StopIteration, av.FFmpegError) as err:
        raise PhotoError(f"{where}: no such frame in a readable video ({err!r})") from None
