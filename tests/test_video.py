import numpy as np

from medvs.figures.views import VIEW_MIN_SIDE
from medvs.report.video import BAND, compose


def test_a_small_picture_is_enlarged_pixel_for_pixel_between_the_bands():
    img = np.random.default_rng(0).integers(0, 256, (150, 200, 3), dtype=np.uint8)
    out = compose(img, "t = 0 s")
    k = 3  # the smallest whole factor bringing the longer side, 200 px, to VIEW_MIN_SIDE
    assert 200 * (k - 1) < VIEW_MIN_SIDE <= 200 * k
    assert out.shape == (150 * k + 2 * BAND, 200 * k, 3)
    pic = out[BAND:BAND + 150 * k]
    assert np.array_equal(pic[::k, ::k], img) and np.array_equal(pic[k - 1::k, k - 1::k], img)


def test_a_large_odd_picture_is_kept_and_padded_to_even_sides():
    img = np.full((481, 641, 3), 200, np.uint8)
    out = compose(img, "t = 0 s")
    assert out.shape[0] % 2 == 0 and out.shape[1] % 2 == 0
    assert np.array_equal(out[BAND:BAND + 481, :641], img)
    assert (out[:BAND] != 30).any() and (out[-BAND:] != 30).any()  # the title and the legend are written
