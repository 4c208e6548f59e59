"""Loaders for measured RoboBee data: tracked markers, transmission pokes, stroke vs frequency.

Formats (see the data README that comes with the measurements):

- **Tracked markers** (video tracking tool export). Row 1 names the tracked points, row 2 the
  columns, in one of two layouts: one time column then x, y per point (``t,x,y,x,y,...``), or a
  time column per point (``t,x,y,t,x,y,...``). ``t`` is video time [s], x, y image coordinates
  [mm]. Empty cells mean a point was lost in that frame.
- **Transmission pokes**: the same tracker layout with three points (actuator tip, two points on
  the wing spar).
- **Stroke vs frequency** tables: columns ``Voltage`` [V], ``Frequency`` [Hz], ``Angle``
  (peak-to-peak stroke [deg]), and optionally ``spar1``, ``spar2`` (pitch angles [deg], 0 where
  not measured).

Every loader returns a frozen dataclass of numpy arrays with a ``report`` listing what was missing
and what was done about it. A malformed file raises :class:`~templatedesign.errors.DataFormatError`
naming ``file:line:column``, what is wrong and what to do.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ...errors import DataFormatError

__all__ = [
    "SAMPLE_POKES",
    "MissingCell",
    "MarkerTrack",
    "StrokeFrequencyTable",
    "load_markers",
    "load_poke",
    "load_stroke_frequency",
]

#: The quasi-static poke recordings shipped with the package (``transmission --example``).
SAMPLE_POKES = tuple(
    sorted(
        (Path(__file__).resolve().parent / "datasets" / "robobee" / "transmission").glob("*.csv")
    )
)

FloatArray = NDArray[np.float64]
MissingPolicy = Literal["interpolate", "drop", "keep"]
_LAYOUT_FIX = (
    "row 2 must name the columns t,x,y,x,y,... (one time column) or t,x,y,t,x,y,... "
    "(a time column per point), as exported by the tracker"
)


@dataclass(frozen=True)
class MissingCell:
    """A point missing from one frame of a tracked-marker file.

    Attributes
    ----------
    line : int
        Line of the file (1-based).
    point : str
        Name of the point.
    action : str
        What the loader did: ``"interpolated"``, ``"held"`` (nearest frame, at the ends),
        ``"dropped frame"`` or ``"kept as NaN"``.
    """

    line: int
    point: str
    action: str


@dataclass(frozen=True)
class MarkerTrack:
    """Tracked 2-D marker positions over the frames of a video.

    Attributes
    ----------
    path : str
        Source file.
    point_names : tuple of str
        Names of the tracked points, in file order.
    t : ndarray, shape (n_frames,)
        Video time of each frame [s] (of the exported, slowed-down video).
    xy : ndarray, shape (n_frames, n_points, 2)
        Image coordinates [mm]; NaN where missing and ``missing="keep"``.
    lines : ndarray of int, shape (n_frames,)
        File line of each frame (1-based).
    layout : str
        ``"shared-time"`` (``t,x,y,x,y,...``) or ``"time-per-point"`` (``t,x,y,t,x,y,...``).
    missing : tuple of MissingCell
        Every point missing from a frame, and what was done.
    report : tuple of str
        Human-readable summary of the above.
    """

    path: str
    point_names: tuple[str, ...]
    t: FloatArray
    xy: FloatArray
    lines: NDArray[np.int64]
    layout: str
    missing: tuple[MissingCell, ...] = ()
    report: tuple[str, ...] = ()

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.xy.shape[0])

    @property
    def n_points(self) -> int:
        """Number of tracked points."""
        return int(self.xy.shape[1])

    def point(self, i: int) -> FloatArray:
        """Positions of point ``i`` over the frames, shape (n_frames, 2) [mm]."""
        return self.xy[:, i, :]


@dataclass(frozen=True)
class StrokeFrequencyTable:
    """Peak-to-peak stroke measured against drive frequency at several voltages.

    Attributes
    ----------
    path, name : str
        Source file and its stem (the vehicle / wing / hinge combination).
    voltage_V, frequency_hz, stroke_pp_deg : ndarray
        Drive voltage [V], drive frequency [Hz] and peak-to-peak stroke [deg] per row.
    pitch1_deg, pitch2_deg : ndarray
        Pitch (hinge) angles [deg] where measured, NaN elsewhere (the files use 0 for "not
        measured").
    lines : ndarray of int
        File line of each row.
    report : tuple of str
        Rows that were dropped and why, and voltages decoded.
    wing_side : ndarray of str, optional
        Which wing a row measured (``""`` where the table does not say), from the voltage codes.
    """

    path: str
    name: str
    voltage_V: FloatArray
    frequency_hz: FloatArray
    stroke_pp_deg: FloatArray
    pitch1_deg: FloatArray
    pitch2_deg: FloatArray
    lines: NDArray[np.int64]
    report: tuple[str, ...] = ()
    wing_side: NDArray[np.str_] | None = None

    @property
    def sides(self) -> NDArray[np.str_]:
        """``wing_side``, or ``""`` for every row."""
        return self.wing_side if self.wing_side is not None else np.full(len(self.lines), "")

    @property
    def normalized_stroke_deg_per_V(self) -> FloatArray:
        """Voltage-normalised stroke, Angle / Voltage [deg/V] (paper Fig. 5)."""
        return self.stroke_pp_deg / self.voltage_V

    @property
    def voltages(self) -> FloatArray:
        """The distinct drive voltages [V], ascending."""
        return np.unique(self.voltage_V)

    def at_voltage(self, voltage_V: float) -> StrokeFrequencyTable:
        """The rows at one drive voltage, sorted by frequency.

        Parameters
        ----------
        voltage_V : float
            Drive voltage [V].

        Returns
        -------
        StrokeFrequencyTable
            A table with those rows only.
        """
        idx = np.flatnonzero(np.isclose(self.voltage_V, voltage_V))
        idx = idx[np.argsort(self.frequency_hz[idx], kind="stable")]
        fields = ("voltage_V", "frequency_hz", "stroke_pp_deg", "pitch1_deg", "pitch2_deg")
        return dataclasses.replace(
            self, **{f: getattr(self, f)[idx] for f in fields}, lines=self.lines[idx],
            wing_side=self.sides[idx],
        )  # fmt: skip


def _read_rows(path: Path) -> list[list[str]]:
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            return [[c.strip() for c in row] for row in csv.reader(fh)]
    except FileNotFoundError:
        raise DataFormatError(
            "file not found", where=str(path), fix="check the path of the data file"
        ) from None
    except IsADirectoryError:
        raise DataFormatError(
            "is a folder, not a data file", where=str(path), fix="give the CSV file"
        ) from None
    except OSError as exc:
        raise DataFormatError(
            f"cannot read the file ({exc.strerror or exc})", where=str(path), fix="check it"
        ) from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise DataFormatError(
            f"not a readable CSV text file ({exc})",
            where=str(path),
            fix="export the data as comma-separated text",
        ) from None


def _number(cell: str, path: Path, line: int, col: int, what: str) -> float:
    """A float from a non-empty cell, or a DataFormatError naming the cell."""
    try:
        value = float(cell)
    except ValueError:
        value = float("nan")
        ok = False
    else:
        ok = np.isfinite(value)
    if not ok:
        raise DataFormatError(
            f"cannot read {cell!r} as a number ({what})",
            where=f"{path}:{line}:{col}",
            fix="correct the cell, or leave it empty if the value is missing",
        )
    return value


def _detect_layout(header: list[str], path: Path) -> tuple[str, int]:
    """Layout and number of points from the column-name row (line 2)."""
    names = [h.lower() for h in header]
    while names and names[-1] == "":
        names.pop()
    where = f"{path}:2"
    if len(names) < 3 or names[0] != "t":
        raise DataFormatError(
            f"expected the column names to start with t,x,y, got {','.join(header[:3])!r}",
            where=f"{where}:1",
            fix=_LAYOUT_FIX,
        )
    per_point = len(names) >= 4 and names[3] == "t"
    pattern = ["t", "x", "y"] if per_point else ["x", "y"]
    body = names if per_point else names[1:]
    for k, name in enumerate(body):
        if name != pattern[k % len(pattern)]:
            col = k + (1 if per_point else 2)
            raise DataFormatError(
                f"unexpected column name {header[col - 1]!r} (expected "
                f"{pattern[k % len(pattern)]!r})",
                where=f"{where}:{col}",
                fix=_LAYOUT_FIX,
            )
    if len(body) % len(pattern):
        raise DataFormatError(
            f"{len(names)} column names do not make whole points",
            where=f"{where}:{len(names)}",
            fix=_LAYOUT_FIX,
        )
    return ("time-per-point" if per_point else "shared-time"), len(body) // len(pattern)


def _point_names(row: list[str], layout: str, n_points: int) -> tuple[str, ...]:
    names = []
    for i in range(n_points):
        cols = range(3 * i, 3 * i + 3) if layout == "time-per-point" else (
            range(0, 3) if i == 0 else range(2 * i + 1, 2 * i + 3)
        )  # fmt: skip
        found = [row[c] for c in cols if c < len(row) and row[c]]
        names.append(found[0] if found else f"point{i + 1}")
    return tuple(names)


def _fill(
    t: FloatArray, v: FloatArray, policy: MissingPolicy
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Fill NaNs of one coordinate over time; returns the values and which were held at ends."""
    good = np.isfinite(v)
    held = np.zeros_like(good)
    if policy != "interpolate" or good.all():
        return v, held
    out = v.copy()
    out[~good] = np.interp(t[~good], t[good], v[good])
    held[~good] = (t[~good] < t[good][0]) | (t[~good] > t[good][-1])
    return out, held


def _check_increasing(t: FloatArray, lines: list[int], path: Path, col: int) -> None:
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise DataFormatError(
            f"time does not increase ({t[bad[0]]:g} then {t[bad[0] + 1]:g})",
            where=f"{path}:{lines[bad[0] + 1]}:{col}",
            fix="sort the frames by time and remove duplicated frames",
        )


def load_markers(
    path: str | Path, *, missing: MissingPolicy = "interpolate", n_points: int | None = None
) -> MarkerTrack:
    """Load a tracked-marker CSV (either tracker layout).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    missing : {"interpolate", "drop", "keep"}, optional
        What to do with a point missing from a frame: interpolate linearly in time (held at the
        nearest frame at the ends), drop the frame, or keep NaN. Every case is reported.
    n_points : int, optional
        Required number of tracked points.

    Returns
    -------
    MarkerTrack
        The positions, with the report of missing cells.

    Raises
    ------
    DataFormatError
        For a missing file, unknown layout, non-numeric cell, extra columns, non-increasing
        time, a point never tracked, or the wrong number of points.
    """
    path = Path(path)
    if missing not in ("interpolate", "drop", "keep"):
        raise ValueError(f"missing must be 'interpolate', 'drop' or 'keep', got {missing!r}")
    rows = _read_rows(path)
    if len(rows) < 4:
        raise DataFormatError(
            f"only {len(rows)} lines: expected point names, column names and at least two frames",
            where=f"{path}:{max(len(rows), 1)}:1",
            fix="export the whole tracked sequence with its two header rows",
        )
    layout, n = _detect_layout(rows[1], path)
    if n_points is not None and n != n_points:
        raise DataFormatError(
            f"expected {n_points} tracked points, found {n}",
            where=f"{path}:2:1",
            fix=f"track exactly {n_points} points (see the data README for their order)",
        )
    names = _point_names(rows[0], layout, n)
    width = 3 * n if layout == "time-per-point" else 1 + 2 * n
    data = [(k + 1, r) for k, r in enumerate(rows) if k >= 2 and any(r)]
    times = np.full((len(data), n), np.nan)
    xy = np.full((len(data), n, 2), np.nan)
    report: list[str] = []
    for j, (line, row) in enumerate(data):
        extra = [c for c in range(width, len(row)) if row[c]]
        if extra:
            raise DataFormatError(
                f"{len(row)} columns but the header has {width}",
                where=f"{path}:{line}:{extra[0] + 1}",
                fix="remove the extra cells or add their column names to rows 1-2",
            )
        row = row + [""] * (width - len(row))
        for i in range(n):
            tc, xc = (3 * i, 3 * i + 1) if layout == "time-per-point" else (0, 1 + 2 * i)
            spec = ((tc, "t"), (xc, "x"), (xc + 1, "y"))
            vals = [
                _number(row[c], path, line, c + 1, f"point {names[i]}, {q}") if row[c] else np.nan
                for c, q in spec
            ]
            times[j, i] = vals[0]
            if np.isfinite(vals).all():
                xy[j, i] = vals[1:]
    # one time axis for all points
    have_t = np.isfinite(times)
    any_t = have_t.any(axis=1)
    t_hi = np.where(have_t, times, -np.inf).max(axis=1)
    t_lo = np.where(have_t, times, np.inf).min(axis=1)
    shared = np.where(any_t, t_hi, np.nan)
    if layout == "time-per-point" and np.any(
        any_t & (t_hi - t_lo > 1e-9 * np.maximum(1.0, np.abs(t_hi)))
    ):
        ref = int(np.argmax(have_t.sum(axis=0)))
        report.append(
            "the points' time columns differ; positions interpolated onto the times of "
            f"{names[ref]}"
        )
        shared = times[:, ref].copy()
        for i in range(n):
            ok = np.flatnonzero(np.isfinite(times[:, i]) & np.isfinite(xy[:, i, 0]))
            _check_increasing(times[ok, i], [data[k][0] for k in ok], path, 3 * i + 1)
            for c in range(2):
                xy[:, i, c] = np.interp(
                    shared, times[ok, i], xy[ok, i, c], left=np.nan, right=np.nan
                )
    lines = np.array([line for line, _ in data], dtype=np.int64)
    no_time = ~np.isfinite(shared)
    if no_time.any():
        report.append(
            f"{int(no_time.sum())} rows without a time dropped (lines "
            f"{', '.join(map(str, lines[no_time][:10]))}{'...' if no_time.sum() > 10 else ''})"
        )
        keep = ~no_time
        shared, xy, lines = shared[keep], xy[keep], lines[keep]
    _check_increasing(shared, list(lines), path, 1)
    for i in range(n):
        if np.isfinite(xy[:, i, 0]).sum() < 2:
            raise DataFormatError(
                f"point {names[i]} has fewer than two tracked frames",
                where=f"{path}:1",
                fix="re-track the point or remove its columns",
            )
    return _apply_missing(path, names, shared, xy, lines, layout, missing, report)


def _apply_missing(
    path: Path,
    names: tuple[str, ...],
    t: FloatArray,
    xy: FloatArray,
    lines: NDArray[np.int64],
    layout: str,
    policy: MissingPolicy,
    report: list[str],
) -> MarkerTrack:
    gone = ~np.isfinite(xy).all(axis=2)
    cells: list[MissingCell] = []
    if policy == "drop":
        frames = gone.any(axis=1)
        for j, i in zip(*np.nonzero(gone)):
            cells.append(MissingCell(int(lines[j]), names[i], "dropped frame"))
        t, xy, lines = t[~frames], xy[~frames], lines[~frames]
        if frames.any():
            report.append(f"{int(frames.sum())} frames with a missing point dropped")
    else:
        for i in range(len(names)):
            held = np.zeros(len(t), dtype=bool)
            for c in range(2):
                xy[:, i, c], h = _fill(t, xy[:, i, c], policy)
                held |= h
            for j in np.flatnonzero(gone[:, i]):
                action = {"keep": "kept as NaN"}.get(policy, "held" if held[j] else "interpolated")
                cells.append(MissingCell(int(lines[j]), names[i], action))
        if cells:
            by_point: dict[str, list[int]] = {}
            for m in cells:
                by_point.setdefault(m.point, []).append(m.line)
            verb = "kept as NaN" if policy == "keep" else "interpolated in time"
            for name, ls in by_point.items():
                report.append(f"point {name} missing on lines {', '.join(map(str, ls))}: {verb}")
    if len(t) < 2:
        raise DataFormatError(
            "fewer than two complete frames remain",
            where=str(path),
            fix="use missing='interpolate', or re-track the lost points",
        )
    return MarkerTrack(
        path=str(path), point_names=names, t=t, xy=xy, lines=lines, layout=layout,
        missing=tuple(cells), report=tuple(report),
    )  # fmt: skip


def load_poke(path: str | Path, *, missing: MissingPolicy = "interpolate") -> MarkerTrack:
    """Load a transmission "poke" file: actuator tip and two spar points.

    Parameters
    ----------
    path : str or Path
        The CSV file (tracker layout, three points).
    missing : {"interpolate", "drop", "keep"}, optional
        Handling of missing points, as in :func:`load_markers`.

    Returns
    -------
    MarkerTrack
        Three points: the actuator tip, then two points on the wing spar.

    Raises
    ------
    DataFormatError
        If the file is malformed or does not hold three points.
    """
    return load_markers(path, missing=missing, n_points=3)


def load_stroke_frequency(
    path: str | Path,
    *,
    voltage_codes: Mapping[float, tuple[float, str]] | None = None,
    name: str | None = None,
) -> StrokeFrequencyTable:
    """Load a stroke-vs-frequency ("normstroke") table.

    Parameters
    ----------
    path : str or Path
        CSV with columns ``Voltage``, ``Frequency``, ``Angle`` and optionally ``spar1``,
        ``spar2`` (any order, case-insensitive).
    voltage_codes : mapping, optional
        Table voltage [V] -> (drive voltage [V], wing side), e.g. ``{181: (180, "right")}``:
        the authors' tables code the right wing at 180 V as 181 (a data manifest gives these).
    name : str, optional
        Dataset name (default: the file stem).

    Returns
    -------
    StrokeFrequencyTable
        Rows with an empty voltage, frequency or angle are dropped and reported; an empty or zero
        pitch is NaN.

    Raises
    ------
    DataFormatError
        For a missing required column, a non-numeric cell, or a non-positive voltage/frequency.
    """
    path = Path(path)
    dataset = name or path.stem
    rows = _read_rows(path)
    if not rows:
        raise DataFormatError("empty file", where=f"{path}:1:1", fix="check the file")
    header = [h.lower() for h in rows[0]]
    cols: dict[str, int] = {}
    for name in ("voltage", "frequency", "angle", "spar1", "spar2"):
        if name in header:
            cols[name] = header.index(name)
        elif name in ("voltage", "frequency", "angle"):
            raise DataFormatError(
                f"no {name!r} column (columns are {', '.join(rows[0])})",
                where=f"{path}:1:1",
                fix="the first row must name the columns Voltage,Frequency,Angle[,spar1,spar2]",
            )
    out: dict[str, list[float]] = {k: [] for k in ("voltage", "frequency", "angle", "p1", "p2")}
    lines: list[int] = []
    report: list[str] = []
    for k, row in enumerate(rows[1:], start=2):
        if not any(row):
            continue
        row = row + [""] * (len(header) - len(row))
        req = {n: row[cols[n]] for n in ("voltage", "frequency", "angle")}
        if not all(req.values()):
            empty = [n for n, v in req.items() if not v]
            report.append(f"line {k}: empty {', '.join(empty)}; row dropped")
            continue
        vals = {n: _number(v, path, k, cols[n] + 1, n) for n, v in req.items()}
        for n in ("voltage", "frequency"):
            if vals[n] <= 0:
                raise DataFormatError(
                    f"{n} must be positive, got {vals[n]:g}",
                    where=f"{path}:{k}:{cols[n] + 1}",
                    fix="correct the cell or remove the row",
                )
        for n, key in (("spar1", "p1"), ("spar2", "p2")):
            cell = row[cols[n]] if n in cols else ""
            value = _number(cell, path, k, cols[n] + 1, n) if cell else 0.0
            out[key].append(value if value != 0 else np.nan)
        for n in ("voltage", "frequency", "angle"):
            out[n].append(vals[n])
        lines.append(k)
    if not lines:
        raise DataFormatError(
            "no usable rows", where=f"{path}:2:1", fix="the table needs at least one full row"
        )
    raw = np.array(out["voltage"])
    volts, sides = raw.copy(), np.full(len(raw), "", dtype="<U16")
    for code, (v, side) in (voltage_codes or {}).items():
        hit = np.isclose(raw, code)
        if hit.any() and not np.isclose(code, v):
            report.append(f"voltage {code:g} read as {v:g} V, {side} wing ({int(hit.sum())} rows)")
        volts[hit], sides[hit] = v, side
    return StrokeFrequencyTable(
        path=str(path), name=dataset, voltage_V=volts, wing_side=sides,
        frequency_hz=np.array(out["frequency"]), stroke_pp_deg=np.array(out["angle"]),
        pitch1_deg=np.array(out["p1"]), pitch2_deg=np.array(out["p2"]),
        lines=np.array(lines, dtype=np.int64), report=tuple(report),
    )  # fmt: skip
