"""The notebook animation of a result: the GIF embedded in the HTML, no figure left open."""

from __future__ import annotations

import base64
import io
import re

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from templatedesign.present.animate import MotionAnimation, gif_bytes, write_gif


@pytest.fixture(scope="module")
def resonator_result():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    built = build(validate({"preset": "resonator"}))
    return built.solve()


def _embedded_gif(text: str) -> Image.Image:
    (data,) = re.findall(r'<img src="data:image/gif;base64,([A-Za-z0-9+/=]+)"', text)
    return Image.open(io.BytesIO(base64.b64decode(data)))


def test_the_html_embeds_the_animated_gif_and_no_figure_is_left_open(resonator_result):
    r = resonator_result
    plt.close("all")
    anim = r.animation(frames=12, fps=10)
    assert plt.get_fignums() == []  # nothing for a notebook to show a second time
    assert isinstance(anim, MotionAnimation)
    text = anim._repr_html_()
    assert text == anim.to_html() and text.count("<img") == 1
    with _embedded_gif(text) as im:
        assert im.format == "GIF" and im.n_frames == 12
        assert im.info.get("loop") == 0 and im.info.get("duration") == 100
        assert (anim.width, anim.height) == im.size and im.size[0] == 640
        im.seek(0)
        first = np.asarray(im.convert("L"), float)
        im.seek(3)  # a quarter cycle later the markers and the cursor have moved
        quarter = np.asarray(im.convert("L"), float)
    assert 1e-4 < np.mean(np.abs(first - quarter) > 30) < 0.2
    assert f'width="{anim.width}"' in text and 'alt="resonator' in text
    assert "frames=12" in repr(anim) and len(repr(anim)) < 200


def test_the_gif_is_the_one_write_gif_writes(resonator_result, tmp_path):
    """Rendering is deterministic: the notebook's GIF, the saved one and write_gif's agree."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    model = build(validate({"preset": "resonator"})).model
    r = resonator_result
    anim = r.animation(frames=8)
    path = write_gif(model, r, tmp_path / "sub" / "m.gif", frames=8)
    assert path.read_bytes() == anim.gif == gif_bytes(model, r, frames=8)
    assert anim.save(tmp_path / "other" / "n.gif").read_bytes() == anim.gif


def test_animate_leaves_no_pyplot_figure_and_still_plays(resonator_result):
    r = resonator_result
    plt.close("all")
    anim = r.animate(frames=4)
    assert plt.get_fignums() == []
    text = anim.to_jshtml()  # the matplotlib route still works on its own figure
    assert text.count("data:image/png;base64") == 4
    assert plt.get_fignums() == []


def test_a_result_without_its_model_says_what_to_call(resonator_result):
    from dataclasses import replace

    r = replace(resonator_result, model=None)
    with pytest.raises(ValueError, match="notebook_animation"):
        r.animation()
