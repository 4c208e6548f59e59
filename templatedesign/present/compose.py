"""Images put side by side: one figure with a titled column per image (e.g. one per formulation)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

__all__ = ["side_by_side"]


def side_by_side(
    images: Sequence[str | Path],
    titles: Sequence[str],
    path: str | Path,
    *,
    suptitle: str | None = None,
    dpi: float = 100.0,
) -> Path:
    """Write one PNG showing ``images`` in columns, each under its title, at their own resolution.

    Parameters
    ----------
    images : sequence of str or Path
        PNG files, left to right.
    titles : sequence of str
        The title of each column.
    path : str or Path
        The PNG written (its folder is created).
    suptitle : str, optional
        A title over all columns.
    dpi : float
        Pixels per inch of the written figure: each column is as wide [px] as its image, so no
        image is scaled down.

    Returns
    -------
    Path
    """
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    if len(images) != len(titles) or not images:
        raise ValueError("side_by_side: give one title per image, and at least one image")
    pixels = [mpimg.imread(str(p)) for p in images]
    widths = [float(a.shape[1]) for a in pixels]
    height = max(float(a.shape[0]) for a in pixels)
    band = 0.08 * height * (2 if suptitle else 1)  # room for the titles [px]
    size = 0.45 * 0.08 * height * 72.0 / dpi  # title font [pt]: about half its band
    fig = plt.figure(figsize=(sum(widths) / dpi, (height + band) / dpi), dpi=dpi)
    left = 0.0
    top = height / (height + band)
    for a, title, w in zip(pixels, titles, widths, strict=True):
        frac_w = w / sum(widths)
        frac_h = a.shape[0] / (height + band)
        ax = fig.add_axes((left, top - frac_h, frac_w, frac_h))
        ax.imshow(a, interpolation="none")
        ax.set_axis_off()
        y = top + 0.5 * band / (height + band) / (2 if suptitle else 1)
        fig.text(
            left + frac_w / 2, y, title, ha="center", va="center", fontsize=size, weight="bold"
        )
        left += frac_w
    if suptitle:
        y = 1.0 - 0.25 * band / (height + band)
        fig.text(0.5, y, suptitle, ha="center", va="center", fontsize=size)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
