"""Why a passive coordinate departs from its template: the departure split into harmonics.

The design's trajectory q of a perturbed coordinate and its template y are periodic samples of
one cycle. Their difference d = q - y splits into its cycle mean (an offset), its fundamental (a
change of amplitude and phase) and the harmonics 2 and above (a change of shape). Each part is
given as a fraction of the template's amplitude, and the note that a solve's message carries
names the largest: harmonics and phase come from the dynamics (a force that is not linear in the
motion, such as quadratic drag, adds harmonics and shifts the phase of a passive response), which
no bound can undo. Active bounds are named only as a possibility, and only those whose multiplier
is not zero (relaxing a bound whose multiplier is zero cannot change the optimum to first order);
whether relaxing them helps is not checked, and the note says so.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .fourier import FourierSeries, phase_difference_deg

__all__ = ["departure_parts", "departure_note"]


def departure_parts(q: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """The departure of samples ``q`` from a template ``y`` (one cycle each), by harmonic.

    Parameters
    ----------
    q, y : ndarray, shape (N,)
        The design's trajectory and the template over one cycle (end point excluded) [unit].

    Returns
    -------
    dict
        ``offset``, ``fundamental``, ``harmonics``: the cycle mean, the fundamental amplitude
        and the root-sum-square amplitude of harmonics 2.. of ``q - y``, each divided by the
        template's amplitude (half its peak-to-peak) [-]; ``amplitude_ratio`` (fundamental of q
        over that of y) [-], ``phase_deg`` (phase of q's fundamental minus y's) and
        ``template_phase_deg`` (y's, sine convention) [deg],
        ``harmonic_ratio`` and ``template_harmonic_ratio`` (root-sum-square of harmonics 2.. over
        the fundamental, of q and of y) [-]; ``amplitude_part`` and ``phase_part``, the
        fundamental's departure from a change of amplitude alone and of phase alone [-].
    """
    q = np.asarray(q, float)
    y = np.asarray(y, float)
    amp = max(float(np.ptp(y)) / 2, 1e-300)
    fd, fq, fy = (FourierSeries.from_samples(v) for v in (q - y, q, y))

    def rss(f: FourierSeries) -> float:
        return float(np.sqrt(sum(f.amplitude(h)[0] ** 2 for h in range(2, f.harmonics + 1))))

    a1q, a1y = float(fq.amplitude(1)[0]), float(fy.amplitude(1)[0])
    phase = phase_difference_deg(fq.phase_deg(1), fy.phase_deg(1))
    return {
        "offset": abs(float(fd.cos[0, 0])) / amp,
        "fundamental": float(fd.amplitude(1)[0]) / amp,
        "harmonics": rss(fd) / amp,
        "amplitude_ratio": a1q / max(a1y, 1e-300),
        "phase_deg": phase,
        "template_phase_deg": float(fy.phase_deg(1)),
        # the fundamental's share split: |A_q - A_y| and the chord min(A) * 2 sin(|dphase| / 2)
        "amplitude_part": abs(a1q - a1y) / amp,
        "phase_part": min(a1q, a1y) * 2 * abs(np.sin(np.radians(phase) / 2)) / amp,
        "harmonic_ratio": rss(fq) / max(a1q, 1e-300),
        "template_harmonic_ratio": rss(fy) / max(a1y, 1e-300),
    }


def departure_note(
    name: str,
    deviation: float,
    parts: dict[str, float],
    *,
    held: Sequence[str] = (),
    dy_step_active: bool = False,
) -> str:
    """The note of a solve whose coordinate ``name`` departs from its template.

    Parameters
    ----------
    name : str
        The coordinate.
    deviation : float
        Largest |q - y| over the cycle, as a fraction of the template's amplitude [-].
    parts : dict
        :func:`departure_parts` of the coordinate.
    held : sequence of str
        Active constraints and bounds with a nonzero multiplier.
    dy_step_active : bool
        Whether the knot-to-knot perturbation bound is active.
    """
    msg = f"note: {name} departs from the template by {deviation:.0%} of its amplitude"
    if dy_step_active:
        msg += " (the knot-to-knot perturbation bound solver.dy_step_max is active)"
    shape = (
        f"{name}'s response has harmonics of {parts['harmonic_ratio']:.0%} of its fundamental "
        f"(the template's {parts['template_harmonic_ratio']:.0%}), its fundamental is "
        f"{parts['amplitude_ratio']:.2f} x the template's and shifted by "
        f"{parts['phase_deg']:+.1f} deg"
    )
    largest = max(("offset", "fundamental", "harmonics"), key=lambda k: parts[k])
    if largest == "harmonics":
        why = (
            "most of the departure is in harmonics 2 and up: the dynamics shape the passive "
            "response (a force that is not linear in the motion, such as quadratic drag, adds "
            "harmonics), which no design bound undoes; a template with that shape (simulated or "
            "measured) is one the design can follow"
        )
    elif largest == "fundamental" and parts["amplitude_part"] >= parts["phase_part"]:
        why = (
            f"most of the departure is the fundamental's amplitude ({parts['amplitude_ratio']:.2f}"
            " x the template's): at the optimum the design does not reach the template's "
            "amplitude; a larger dy weight may hold it closer, at the cost of the other "
            "objective terms"
        )
    elif largest == "fundamental":
        target = parts["template_phase_deg"] + parts["phase_deg"]
        why = (
            f"most of the departure is the fundamental's phase ({parts['phase_deg']:+.1f} deg): "
            "damping and drag set the phase of a passive response, which no design bound "
            f"undoes; a template with {name}'s phase near {target:.0f} deg "
            "(template.phases_deg for a sinusoid) is one the design can follow"
        )
    else:
        why = (
            "most of the departure is an offset of the cycle mean: nothing restores the mean "
            f"position of {name} firmly (a soft or missing spring)"
        )
    msg += f": {shape}; {why}"
    if held:
        msg += (
            f". Active with a nonzero multiplier: {', '.join(held[:6])}; relaxing them may also "
            f"let {name} follow the template (not checked: re-solve with them relaxed to see)"
        )
    else:
        msg += ". No design bound or constraint with a nonzero multiplier is active"
    return msg
