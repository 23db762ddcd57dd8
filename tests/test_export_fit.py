"""How a painted view fills the dataset's square frame: pad (whole view, black bars), crop (centre), stretch."""

from __future__ import annotations

import numpy as np
import pytest

from robopaint_studio.export.episode import fit_frame, render_width


def _ramp(h: int, w: int) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    return np.stack([xx % 256, yy % 256, (xx + yy) % 256], -1).astype(np.uint8) | 1  # never black


def test_render_width_keeps_the_view_aspect() -> None:
    assert render_width((1920, 1200), (224, 224), "pad") == 224  # 224 x 140, padded to 224
    assert render_width((1920, 1200), (224, 224), "crop") == 359  # 359 x 224, the centre kept
    assert render_width((1920, 1200), (224, 224), "stretch") == 359
    assert render_width((1200, 1920), (224, 224), "pad") == 140  # portrait: bars left and right
    assert render_width((100, 50), (224, 224), "crop") == 100  # never wider than the view itself
    with pytest.raises(ValueError, match="fit must be one of"):
        render_width((1920, 1200), (224, 224), "zoom")  # type: ignore[arg-type]


def test_pad_centres_the_whole_view_between_black_bars() -> None:
    img = _ramp(140, 224)
    out = fit_frame(img, (224, 224), "pad")
    assert out.shape == (224, 224, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(out[42:182], img)
    assert not out[:42].any() and not out[182:].any()
    # a view rendered at another size is resized into the frame first, still centred
    out = fit_frame(_ramp(280, 448), (224, 224), "pad")
    assert not out[:42].any() and not out[182:].any() and out[42:182].all()


def test_crop_keeps_the_centre_and_stretch_the_whole() -> None:
    img = _ramp(224, 359)
    out = fit_frame(img, (224, 224), "crop")
    np.testing.assert_array_equal(out, img[:, 67:291])
    stretched = fit_frame(img, (224, 224), "stretch")
    assert stretched.shape == (224, 224, 3) and stretched.all()
    same = _ramp(224, 224)
    np.testing.assert_array_equal(fit_frame(same, (224, 224), "pad"), same)
