"""Figures for the transmission: linkage poses and slopes (paper Fig. 4A-B), measured data.

Every function takes a result object, draws on ``ax=`` (a new figure if omitted) and returns the
artists it made. Nothing here computes physics: the linkage poses come from
:func:`templatedesign.models.robobee.mechanism.linkage_pose`, everything else is read from the results.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .mechanism.linkage import linkage_pose
from .mechanism.synthesis import LinkageResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .kinematics.cycle import WingKinematics
    from .transmission_data import TransmissionMeasurement

__all__ = [
    "plot_linkage_poses",
    "plot_transmission_ratio",
    "plot_mechanism",
    "plot_wing_kinematics",
    "plot_transmission_measurement",
]


def _axes(ax: Axes | None) -> Axes:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, ax = plt.subplots()
    return ax


def plot_linkage_poses(
    result: LinkageResult,
    *,
    positions_mm: Any = None,
    wing_length_mm: float | None = None,
    ax: Axes | None = None,
) -> list[Any]:
    """Overlaid top views of the linkage at several actuator positions (like Fig. 4A).

    Parameters
    ----------
    result : LinkageResult
        The linkage to draw (from :func:`~templatedesign.models.robobee.mechanism.synthesize_linkage` or
        :func:`~templatedesign.models.robobee.mechanism.analyse_linkage`).
    positions_mm : array_like, optional
        Actuator displacements to draw [mm]; default five positions from ``-qact_max`` to
        ``+qact_max`` (steps of 0.15 mm for the default 0.3 mm).
    wing_length_mm : float, optional
        Length of the wing stub drawn from the axis, opposite the crank [mm]; default ``2 l3``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on.

    Returns
    -------
    list
        The line artists (crank, coupler, wing stub per pose, then the actuator line).
    """
    ax = _axes(ax)
    if positions_mm is None:
        positions_mm = np.linspace(-result.qact_max_mm, result.qact_max_mm, 5)
    pose = linkage_pose(result.links, positions_mm)
    stub = 2.0 * result.links.l3 if wing_length_mm is None else float(wing_length_mm)
    import matplotlib as mpl

    cmap = mpl.colormaps["coolwarm"]
    artists: list[Any] = []
    n = len(pose.x_mm)
    for i in range(n):
        colour = cmap(i / max(n - 1, 1))
        o, c, p = pose.wing_axis, pose.crank_tip[i], pose.actuator_tip[i]
        direction = c / np.linalg.norm(c)
        tip = -stub * direction
        label = f"x = {pose.x_mm[i]:+.2f} mm"
        artists += ax.plot([o[0], c[0]], [o[1], c[1]], "-o", color=colour, lw=2, label=label)
        artists += ax.plot([c[0], p[0]], [c[1], p[1]], "-o", color=colour, lw=1.5)
        artists += ax.plot([o[0], tip[0]], [o[1], tip[1]], "--", color=colour, lw=1)
    xs = pose.actuator_tip[:, 0]
    span = xs.max() - xs.min()
    artists += ax.plot(
        [xs.min() - 0.3 * span, xs.max() + 0.3 * span],
        [result.links.l1] * 2,
        ":",
        color="0.4",
        lw=1,
        label="actuator line",
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    links = result.links
    ax.set_title(f"l1 = {links.l1:.3g}, l2 = {links.l2:.3g}, l3 = {links.l3:.3g} mm")
    ax.legend(fontsize="small")
    return artists


def plot_transmission_ratio(result: LinkageResult, *, ax: Axes | None = None) -> list[Any]:
    """dtau/dx of the linkage against the ideal cubic and the linear transmission (Fig. 4B).

    Parameters
    ----------
    result : LinkageResult
        Linkage result holding the slopes on the stroke grid.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on.

    Returns
    -------
    list
        The three line artists: linkage, cubic, linear.
    """
    ax = _axes(ax)
    artists: list[Any] = []
    artists += ax.plot(result.x_mm, result.dtau_dx, color="tab:blue", lw=2, label="linkage")
    artists += ax.plot(
        result.x_mm,
        result.dtau_dx_target,
        color="tab:green",
        lw=2,
        label=f"cubic tau1={result.target_tau1:.3g}, tau2={result.target_tau2:.3g}",
    )
    artists += ax.plot(
        result.x_mm, result.dtau_dx_linear, color="goldenrod", lw=2, label="linear (tau2 = 0)"
    )
    ax.set_xlabel("actuator displacement x [mm]")
    ax.set_ylabel("dtau/dx [rad/mm]")
    ax.set_title(f"max EMA error {100 * result.max_rel_ema_error:.1f} %")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return artists


def plot_mechanism(result: LinkageResult, *, axes: Any = None) -> dict[str, list[Any]]:
    """Both panels of Fig. 4A-B side by side.

    Parameters
    ----------
    result : LinkageResult
        Linkage result.
    axes : sequence of two matplotlib.axes.Axes, optional
        Axes for the poses and the slopes; a new figure if omitted.

    Returns
    -------
    dict
        ``{"poses": [...], "ratio": [...]}`` artists.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    return {
        "poses": plot_linkage_poses(result, ax=axes[0]),
        "ratio": plot_transmission_ratio(result, ax=axes[1]),
    }


def plot_wing_kinematics(
    kinematics: WingKinematics, *, n_points: int = 200, ax: Axes | None = None
) -> list[Any]:
    """Stroke and hinge angle over one cycle: measured frames and the Fourier series.

    Parameters
    ----------
    kinematics : WingKinematics
        Result of :func:`templatedesign.models.robobee.kinematics.wing_kinematics_from_markers`.
    n_points : int, optional
        Number of points on which the smoothed series is drawn.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on.

    Returns
    -------
    list
        Artists: measured stroke, smoothed stroke, measured hinge, smoothed hinge.
    """
    ax = _axes(ax)
    dense = kinematics.resample(n_points)
    t_dense = np.append(dense.t_ms, dense.period_ms)
    phi = np.degrees(np.append(dense.q[:, 0], dense.q[0, 0]))
    psi = np.degrees(np.append(dense.q[:, 1], dense.q[0, 1]))
    artists: list[Any] = []
    artists += ax.plot(
        kinematics.t_ms, np.degrees(kinematics.phi_measured), "o", ms=3, color="tab:blue"
    )
    artists += ax.plot(
        t_dense, phi, color="tab:blue", label=f"stroke phi ({kinematics.stroke_pp_deg:.0f} deg pp)"
    )
    artists += ax.plot(
        kinematics.t_ms, np.degrees(kinematics.psi_measured), "o", ms=3, color="tab:orange"
    )
    artists += ax.plot(
        t_dense, psi, color="tab:orange", label=f"hinge psi ({kinematics.hinge_pp_deg:.0f} deg pp)"
    )
    ax.set_xlabel("t [ms]")
    ax.set_ylabel("angle [deg]")
    ax.set_title(
        f"{kinematics.frequency_hz:g} Hz, Fourier series with {kinematics.n_harmonics} harmonics"
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return artists


def plot_transmission_measurement(
    measurement: TransmissionMeasurement, *, axes: Any = None
) -> dict[str, list[Any]]:
    """Measured transmission function and slope against the fitted cubic.

    Parameters
    ----------
    measurement : TransmissionMeasurement
        Result of :func:`templatedesign.models.robobee.transmission_data.transmission_from_poke`.
    axes : sequence of two matplotlib.axes.Axes, optional
        Axes for tau(x) and dtau/dx; a new figure if omitted.

    Returns
    -------
    dict
        ``{"tau": [...], "slope": [...]}`` artists.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    m = measurement
    left: list[Any] = []
    left += axes[0].plot(m.x_mm, m.angle_rad, ".", color="0.6", ms=3, label="frames")
    left.append(
        axes[0].errorbar(
            m.bin_x_mm,
            m.bin_mean_rad,
            yerr=m.bin_std_rad,
            fmt="o",
            color="tab:blue",
            ms=4,
            label="binned (mean ± std)",
        )  # fmt: skip
    )
    left += axes[0].plot(
        m.fit_x_mm,
        m.fit_tau_rad,
        color="tab:green",
        label=f"tau1={m.tau1:.2f}±{m.tau1_se:.2f}, tau2={m.tau2:.1f}±{m.tau2_se:.1f}",
    )
    axes[0].set_xlabel("actuator displacement x [mm]")
    axes[0].set_ylabel("wing angle [rad]")
    axes[0].legend(fontsize="small")
    axes[0].grid(True, alpha=0.3)
    right: list[Any] = []
    right += axes[1].plot(
        m.bin_x_mm, m.slope_rad_per_mm, "o-", color="tab:blue", label="binned, finite differences"
    )
    right += axes[1].plot(m.fit_x_mm, m.fit_slope_rad_per_mm, color="tab:green", label="cubic fit")
    axes[1].set_xlabel("actuator displacement x [mm]")
    axes[1].set_ylabel("dtau/dx [rad/mm]")
    axes[1].legend(fontsize="small")
    axes[1].grid(True, alpha=0.3)
    return {"tau": left, "slope": right}
