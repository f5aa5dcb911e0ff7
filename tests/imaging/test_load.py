"""Reading photos: formats, bit depths, colour, and files that are not photos."""

import cv2
import numpy as np
import pytest

from imaging import PhotoError, load_photo, to_grey


def test_png_tiff16_jpeg_and_colour(tmp_path, rng):
    grey8 = rng.integers(0, 256, (40, 60), dtype=np.uint8)
    grey16 = rng.integers(0, 65536, (40, 60), dtype=np.uint16)
    cv2.imwrite(str(tmp_path / "a.png"), grey8)
    cv2.imwrite(str(tmp_path / "b.tiff"), grey16)
    cv2.imwrite(str(tmp_path / "c.jpg"), grey8, [cv2.IMWRITE_JPEG_QUALITY, 100])
    a, da = load_photo(tmp_path / "a.png")
    b, db = load_photo(tmp_path / "b.tiff")
    c, dc = load_photo(tmp_path / "c.jpg")
    assert (da, db, dc) == (8, 16, 8)
    assert a.dtype == np.float32 and a.shape == (40, 60)
    np.testing.assert_allclose(a * 255, grey8, atol=1e-3)
    np.testing.assert_allclose(b * 65535, grey16, atol=0.02)
    # JPEG at quality 100 of noise: a few levels at most.
    assert np.abs(c * 255 - grey8).mean() < 3
    bgr = np.zeros((20, 30, 3), np.uint8)
    bgr[..., 2] = 200  # pure red
    np.testing.assert_allclose(to_grey(bgr), 0.299 * 200 / 255, rtol=1e-6)


def test_corrupt_empty_missing_and_tiny(tmp_path):
    (tmp_path / "bad.png").write_bytes(b"\x89PNG not really")
    (tmp_path / "empty.jpg").write_bytes(b"")
    cv2.imwrite(str(tmp_path / "tiny.png"), np.zeros((4, 4), np.uint8))
    for name, message in (("bad.png", "not a readable"), ("empty.jpg", "not a readable"),
                          ("missing.tif", "no such photo"), ("tiny.png", "too small")):
        with pytest.raises(PhotoError, match=message) as err:
            load_photo(tmp_path / name)
        assert name in str(err.value)


def test_to_grey_rejects_odd_arrays():
    with pytest.raises(PhotoError, match="pixel type"):
        to_grey(np.zeros((5, 5), np.int32))
    with pytest.raises(PhotoError, match="channel"):
        to_grey(np.zeros((5, 5, 2), np.uint8))


# What the camera stored for each EXIF orientation value, given the upright
# picture U (EXIF 2.3, tag 0x0112): the viewer undoes it.
STORED = {
    1: lambda u: u,
    2: np.fliplr,
    3: lambda u: u[::-1, ::-1],
    4: np.flipud,
    5: lambda u: u.T,
    6: lambda u: np.rot90(u, 1),   # shown after a quarter turn clockwise
    7: lambda u: u[::-1, ::-1].T,
    8: lambda u: np.rot90(u, -1),  # shown after a quarter turn anticlockwise
}


@pytest.mark.parametrize("orientation", sorted(STORED))
def test_jpeg_exif_orientation_is_applied(tmp_path, orientation):
    from PIL import Image

    # Upright: 24 x 40 px, dark, with two bright blocks that no flip or turn
    # maps onto themselves, so any wrong orientation moves them.
    upright = np.full((24, 40), 20, np.uint8)
    upright[2:8, 3:11] = 230
    upright[14:22, 30:36] = 150
    stored = np.ascontiguousarray(STORED[orientation](upright))
    exif = Image.Exif()
    exif[0x0112] = orientation
    path = tmp_path / f"o{orientation}.jpg"
    Image.fromarray(stored).save(path, exif=exif, quality=100)
    grey, depth = load_photo(path)
    assert depth == 8 and grey.shape == upright.shape
    # JPEG at quality 100 rings a few levels at the blocks' edges; a wrong
    # orientation is off by ~100 levels over the blocks.
    assert np.abs(grey * 255 - upright).mean() < 3
