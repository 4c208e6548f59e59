"""The motion of a design over its cycle: animations, frame strips and the geometry hook.

A model family draws its own geometry with a :class:`GeometryArtist` (three abstract methods)
that its :meth:`~templatedesign.model.family.ModelFamily.geometry_artist` returns (the wing's is
:class:`~templatedesign.models.robobee.draw.WingSection`); :func:`draw_hook` finds the artist of
a model. A model without one is drawn by :class:`CoordinateGauge` (each coordinate as a marker on
its own scale). :func:`animate_design` shows the original and the optimised design side by side
with the coordinates' traces and a moving cursor; :func:`write_gif` renders it as an animated GIF
and :func:`notebook_animation` as a :class:`MotionAnimation` that a notebook plays (the same GIF
inline); :func:`frame_strip` draws a few phases of the cycle as one static figure (for reports and
print). Plots take results and never compute physics.

The figures drawn here are not registered with ``matplotlib.pyplot``: nothing is left open, and a
notebook shows no static copy of the first frame below an animation.
"""

from __future__ import annotations

import base64
import html
import io
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "GeometryArtist",
    "CoordinateGauge",
    "draw_hook",
    "animate_design",
    "frame_strip",
    "write_gif",
    "gif_bytes",
    "notebook_animation",
    "MotionAnimation",
    "DEFAULT_FRAMES",
]

#: Frames of an animation by default (one every other knot of an 80-knot cycle).
DEFAULT_FRAMES = 40

GeometryFactory = Callable[[Any, Mapping[str, float], Mapping[str, Any]], "GeometryArtist"]


class GeometryArtist(ABC):
    """Draws one design of a model at any knot of its cycle.

    Parameters
    ----------
    model : Model
        The model (names, units, constants).
    params : mapping
        The design, name -> value [unit].
    trajectory : mapping
        One cycle as stored in a result: ``q`` (knots x coordinates), ``t`` [ms], ``period`` [ms].

    Notes
    -----
    A subclass implements :meth:`extent` (the drawing's bounding box over the whole cycle, so that
    two designs can share one scale), :meth:`draw` (create the artists on an Axes) and
    :meth:`update` (move them to a knot). ``xlabel`` and ``ylabel`` name the drawing's axes;
    ``equal_aspect`` says whether both axes share one length unit (a drawing to scale).
    """

    xlabel: str = ""
    ylabel: str = ""
    equal_aspect: bool = True

    def __init__(self, model, params: Mapping[str, float], trajectory: Mapping[str, Any]) -> None:
        self.model = model
        self.params = dict(params)
        self.q = np.asarray(trajectory["q"], float)
        self.knots = self.q.shape[0]

    @abstractmethod
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the drawing over the whole cycle [drawing unit]."""

    @abstractmethod
    def draw(self, ax) -> list:
        """Create the artists on ``ax`` (at knot 0); returns them."""

    @abstractmethod
    def update(self, k: int) -> list:
        """Move the artists to knot ``k``; returns the artists changed."""


class CoordinateGauge(GeometryArtist):
    """Any model: each coordinate as a marker sliding along its range over the cycle.

    Angles [rad] are shown in degrees; every other coordinate in its own unit.
    """

    ylabel = "coordinate value [deg or unit]"
    equal_aspect = False

    def __init__(self, model, params, trajectory) -> None:
        super().__init__(model, params, trajectory)
        self.values = np.column_stack(
            [
                np.degrees(self.q[:, j]) if c.unit == "rad" else self.q[:, j]
                for j, c in enumerate(model.coordinates)
            ]
        )
        self._marks = None

    def extent(self) -> tuple[float, float, float, float]:
        lo, hi = float(self.values.min()), float(self.values.max())
        pad = 0.1 * max(hi - lo, 1e-9)
        return -0.5, self.model.n - 0.5, lo - pad, hi + pad

    def draw(self, ax) -> list:
        n = self.model.n
        for j in range(n):
            ax.plot([j, j], [self.values[:, j].min(), self.values[:, j].max()], color="0.7", lw=3)
        self._marks = [
            ax.plot([j], [self.values[0, j]], "o", color=f"C{j}", ms=8)[0] for j in range(n)
        ]
        labels = []
        for c in self.model.coordinates:
            unit = "deg" if c.unit == "rad" else c.unit
            labels.append(f"{c.name} [{unit}]" if unit else c.name)
        ax.set_xticks(range(n), labels)
        return list(self._marks)

    def update(self, k: int) -> list:
        for j, mark in enumerate(self._marks):
            mark.set_ydata([self.values[k % self.knots, j]])
        return list(self._marks)


def draw_hook(model) -> GeometryFactory | None:
    """The geometry artist of ``model``, or None when there is none.

    The model's family gives it (:meth:`~templatedesign.model.family.ModelFamily.geometry_artist`;
    a family of one's own overrides that method).
    """
    return model.family.geometry_artist(model)


def _artists(model, result) -> list[tuple[str, GeometryArtist]]:
    """(label, artist) of the original (when evaluated) and the optimised design."""
    factory = draw_hook(model) or CoordinateGauge
    out = []
    if result.initial_trajectory:
        out.append(("original", _make(factory, model, result.initial_params, result)))
    out.append(("optimised", factory(model, result.params, result.trajectory)))
    return out


def _make(factory, model, params, result):
    try:
        return factory(model, params, result.initial_trajectory)
    except (KeyError, ValueError):  # the factory cannot draw this design: the generic gauge can
        return CoordinateGauge(model, params, result.initial_trajectory)


def _shared_limits(artists: list[GeometryArtist]) -> tuple[float, float, float, float]:
    boxes = np.array([a.extent() for a in artists])
    return boxes[:, 0].min(), boxes[:, 1].max(), boxes[:, 2].min(), boxes[:, 3].max()


def _trace_values(model, traj) -> dict[str, np.ndarray]:
    q = np.asarray(traj["q"], float)
    out = {}
    for j, c in enumerate(model.coordinates):
        out[c.name] = np.degrees(q[:, j]) if c.unit == "rad" else q[:, j]
    return out


class _Scene:
    """The animation's figure: the designs side by side above the traces with a cursor."""

    def __init__(self, model, result, frames: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        if frames < 2:
            raise ValueError(f"frames = {frames}: need at least 2")
        self.frames = frames
        self.model = model
        self.pairs = _artists(model, result)
        limits = _shared_limits([a for _, a in self.pairs])
        top = _panel_height(self.pairs[-1][1], limits, 7.6 / len(self.pairs)) + 0.7
        # not a pyplot figure: nothing stays open, and a notebook does not show it a second time
        self.fig = fig = Figure(figsize=(8.0, top + 2.8), layout="constrained")
        FigureCanvasAgg(fig)
        grid = fig.add_gridspec(2, len(self.pairs), height_ratios=[top, 2.8])
        self.moving: list = []
        for col, (label, art) in enumerate(self.pairs):
            ax = fig.add_subplot(grid[0, col])
            self.moving += art.draw(ax)
            ax.set_xlim(limits[0], limits[1])
            ax.set_ylim(limits[2], limits[3])
            if art.equal_aspect:
                ax.set_aspect("equal", adjustable="box")
            freq = _frequency_hz(result, label)
            ax.set_title(label + (f", {freq:.0f} Hz" if freq else ""), fontsize=10)
            ax.set_xlabel(art.xlabel, fontsize=8)
            ax.set_ylabel(art.ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
        tax = fig.add_subplot(grid[1, :])
        self.cursors = []
        for i, (label, traj) in enumerate(_trajectories(result)):
            style = "--" if label == "original" else "-"
            for j, (name, v) in enumerate(_trace_values(model, traj).items()):
                phase = np.arange(len(v)) / len(v)
                tax.plot(phase, v, style, color=f"C{j}", lw=1.2, label=f"{name}, {label}")
                (dot,) = tax.plot(
                    [0], [v[0]], "o", color=f"C{j}", ms=5, mfc="white" if i == 0 else None
                )
                self.cursors.append((dot, v))
        self.line = tax.axvline(0.0, color="0.3", lw=1)
        tax.set_xlim(0, 1)
        tax.set_xlabel("phase of the cycle [-]", fontsize=8)
        units = sorted({("deg" if c.unit == "rad" else c.unit) for c in model.coordinates} - {""})
        tax.set_ylabel(f"coordinates [{', '.join(units) or '-'}]", fontsize=8)
        tax.legend(fontsize=7, ncol=2, loc="upper right")
        tax.grid(alpha=0.3)
        tax.tick_params(labelsize=7)
        self.title = fig.suptitle(" ", fontsize=10)
        self.moving += [self.line, self.title, *(dot for dot, _ in self.cursors)]
        self.update(0)
        fig.canvas.draw()  # lay the figure out once; frames then only move artists
        fig.set_layout_engine("none")

    def update(self, i: int) -> list:
        phase = (i % self.frames) / self.frames
        for _, art in self.pairs:
            art.update(int(round(phase * art.knots)) % art.knots)
        for dot, v in self.cursors:
            k = int(round(phase * len(v))) % len(v)
            dot.set_data([k / len(v)], [v[k]])
        self.line.set_xdata([phase, phase])
        self.title.set_text(f"{self.model.name}: phase {phase:.2f} of the cycle")
        return self.moving


def _trajectories(result) -> list[tuple[str, Any]]:
    out = []
    if result.initial_trajectory:
        out.append(("original", result.initial_trajectory))
    out.append(("optimised", result.trajectory))
    return out


def _frequency_hz(result, label: str) -> float | None:
    metrics = result.initial_metrics if label == "original" else result.metrics
    return metrics.get("frequency_hz")


def animate_design(model, result, *, frames: int = DEFAULT_FRAMES, interval_ms: float = 50.0):
    """Animate the original and the optimised design over one cycle.

    Parameters
    ----------
    model : Model
        The model of ``result``.
    result : DesignResult
        A solved design (its predicted trajectories; the original when it was evaluated).
    frames : int
        Frames over the cycle (phases equally spaced; both designs at the same phase).
    interval_ms : float
        Time between frames when played [ms of wall time].

    Returns
    -------
    matplotlib.animation.FuncAnimation
        The animation, to change or to save with a matplotlib writer. Its figure is not a pyplot
        figure (``plt.close`` is not needed). To play it in a notebook use
        :func:`notebook_animation` instead: ``anim.to_jshtml()`` redraws the whole figure for
        every frame and embeds each as a PNG (several times slower, ten times larger).
    """
    from matplotlib.animation import FuncAnimation

    scene = _Scene(model, result, frames)
    return FuncAnimation(scene.fig, scene.update, frames=frames, interval=interval_ms, blit=True)


def _render_frames(model, result, frames: int, dpi: float) -> list:
    """The animation's frames as RGB Pillow images.

    The static parts of the figure are drawn once and only the moving artists are redrawn per
    frame (blitting), several times faster than redrawing the whole figure.
    """
    from PIL import Image

    scene = _Scene(model, result, frames)
    fig = scene.fig
    fig.set_dpi(dpi)
    for a in scene.moving:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    size = canvas.get_width_height()
    images = []
    for i in range(frames):
        canvas.restore_region(background)
        for a in scene.update(i):
            fig.draw_artist(a)
        rgba = Image.frombuffer("RGBA", size, bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1)
        images.append(rgba.convert("RGB"))
    return images


def _encode_gif(images: list, fps: float) -> bytes:
    """An animated GIF of ``images`` with one palette for all frames, looping.

    The palette is taken from a few frames spread over the cycle (every frame holds the same
    artists, so their colours are all there); mapping each frame to it without dithering is
    faster than a palette per frame and gives a smaller file.
    """
    from PIL import Image

    picks = images[:: max(1, len(images) // 4)][:4]
    w, h = images[0].size
    sample = Image.new("RGB", (w, h * len(picks)))
    for k, im in enumerate(picks):
        sample.paste(im, (0, k * h))
    palette = sample.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    indexed = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    buf = io.BytesIO()
    indexed[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=indexed[1:],
        duration=round(1000 / fps),
        loop=0,
    )
    return buf.getvalue()


def gif_bytes(
    model, result, *, frames: int = DEFAULT_FRAMES, fps: float = 20.0, dpi: float = 80.0
) -> bytes:
    """The animation of :func:`animate_design` as the bytes of an animated GIF.

    Parameters
    ----------
    model : Model
    result : DesignResult
    frames : int
        Frames over one cycle.
    fps : float
        Frames per second [1/s].
    dpi : float
        Resolution [dots per inch]; the figure is 8 inches (640 pixels at 80 dpi) wide.

    Returns
    -------
    bytes
    """
    return _encode_gif(_render_frames(model, result, frames, dpi), fps)


def write_gif(
    model,
    result,
    path: str | Path,
    *,
    frames: int = DEFAULT_FRAMES,
    fps: float = 20.0,
    dpi: float = 80.0,
) -> Path:
    """Write the animation of :func:`animate_design` as an animated GIF.

    Written with Pillow (as matplotlib's ``PillowWriter`` does; no external program needed). The
    static parts of the figure are drawn once and only the moving artists are redrawn per frame
    (blitting), several times faster than redrawing the whole figure.

    Parameters
    ----------
    model : Model
    result : DesignResult
    path : str or Path
        The ``.gif`` file (its folder is created).
    frames : int
        Frames over one cycle.
    fps : float
        Frames per second [1/s].
    dpi : float
        Resolution [dots per inch]; the figure is 8 inches (640 pixels at 80 dpi) wide.

    Returns
    -------
    Path
    """
    path = Path(path)
    data = gif_bytes(model, result, frames=frames, fps=fps, dpi=dpi)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


@dataclass(frozen=True, repr=False)
class MotionAnimation:
    """A rendered animation that a notebook plays: the GIF of :func:`write_gif`, inline.

    The last expression of a notebook cell displays it (``_repr_html_``: an ``<img>`` holding the
    GIF as base64, so the notebook file keeps it and needs nothing else to show it).

    Attributes
    ----------
    gif : bytes
        The animated GIF (looping).
    frames : int
        Frames over one cycle.
    fps : float
        Frames per second when played [1/s].
    width, height : int
        Size of a frame [pixels].
    title : str
        What it shows (the ``alt`` text of the image).
    """

    gif: bytes
    frames: int
    fps: float
    width: int
    height: int
    title: str = ""

    def _repr_html_(self) -> str:
        data = base64.b64encode(self.gif).decode("ascii")
        alt = html.escape(self.title or "animation", quote=True)
        return (
            f'<img src="data:image/gif;base64,{data}" width="{self.width}" '
            f'height="{self.height}" alt="{alt}" style="max-width:100%;height:auto">'
        )

    def to_html(self) -> str:
        """The HTML that a notebook shows (one ``<img>`` element, self-contained)."""
        return self._repr_html_()

    def save(self, path: str | Path) -> Path:
        """Write the GIF to ``path`` (its folder is created) and return the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(self.gif)
        return path

    def __repr__(self) -> str:
        return (
            f"MotionAnimation({self.title!r}, frames={self.frames}, fps={self.fps:g}, "
            f"{self.width}x{self.height} px, {len(self.gif) / 1024:.0f} KiB GIF)"
        )


def notebook_animation(
    model, result, *, frames: int = DEFAULT_FRAMES, fps: float = 20.0, dpi: float = 80.0
) -> MotionAnimation:
    """The animation of :func:`animate_design`, rendered once, for a notebook to play.

    Renders the frames as :func:`write_gif` does (the figure's static parts once, the moving
    artists per frame) and closes the figure; the result shows itself as the GIF inline.

    Parameters
    ----------
    model : Model
        The model of ``result``.
    result : DesignResult
        A solved design.
    frames : int
        Frames over one cycle.
    fps : float
        Frames per second when played [1/s].
    dpi : float
        Resolution [dots per inch]; the figure is 8 inches (640 pixels at 80 dpi) wide.

    Returns
    -------
    MotionAnimation
    """
    images = _render_frames(model, result, frames, dpi)
    width, height = images[0].size
    shown = " and the ".join(label for label, _ in _trajectories(result))
    title = f"{model.name}: the {shown} motion over one cycle"
    return MotionAnimation(_encode_gif(images, fps), frames, float(fps), width, height, title)


def _panel_height(art: GeometryArtist, limits, width_in: float) -> float:
    """Height [in] of a drawing panel ``width_in`` wide: to scale, or a fixed 1.6 in."""
    if not art.equal_aspect:
        return 1.6
    aspect = (limits[3] - limits[2]) / max(limits[1] - limits[0], 1e-12)
    return float(np.clip(width_in * aspect, 0.4, 4.0))


def frame_strip(model, result, *, frames: int = 6):
    """Static strip of the cycle: one row per phase, one column per design (original, optimised).

    Parameters
    ----------
    model : Model
    result : DesignResult
    frames : int
        Phases shown, equally spaced over the cycle.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    pairs = _artists(model, result)
    limits = _shared_limits([a for _, a in pairs])
    width = 7.0
    row = _panel_height(pairs[-1][1], limits, width / len(pairs)) + 0.1
    fig, axes = plt.subplots(
        frames,
        len(pairs),
        figsize=(width, frames * row + 0.4),
        squeeze=False,
        layout="constrained",
    )
    for c, (label, art) in enumerate(pairs):
        for r in range(frames):
            ax = axes[r, c]
            phase = r / frames
            art.draw(ax)
            art.update(int(round(phase * art.knots)) % art.knots)
            ax.set_xlim(limits[0], limits[1])
            ax.set_ylim(limits[2], limits[3])
            if art.equal_aspect:
                ax.set_aspect("equal", adjustable="box")
            ax.tick_params(labelsize=6, length=2)
            if r < frames - 1:
                ax.set_xticklabels([])
            else:
                ax.set_xlabel(art.xlabel, fontsize=7)
            if r == 0:
                ax.set_title(label, fontsize=9)
            if c == 0:
                ax.set_ylabel(f"phase {phase:.2f}", fontsize=7)
    fig.get_layout_engine().set(h_pad=0.01, hspace=0.0)
    return fig
