"""Periodic steady states of many designs of one model at once, and their verification.

The designs of a batch share the model, so its compiled period map serves all of them: one call
of a CasADi ``map`` over the batch integrates every design's period, with or without the period
map's Jacobian (forward sensitivities). Newton's method on the period map then runs with a
leading batch axis and per-design masks: a design whose orbit is found stops, one that fails
(a large first residual, a non-finite state, no convergence) is handed on its own to
:func:`~templatedesign.verify.simulate.periodic_steady_state`, so it is reported exactly as a
design verified alone. The step count of each design is chosen as there (designs are grouped
by it), and the Floquet multiplier is taken from the monodromy matrix at the final orbit.

Where the time of one verification goes, and what this path does about it:

* the drive at the 2 steps + 1 half steps of the period (a trigonometric series evaluated
  per design): one matrix product for the batch, with the cosines and sines of the uniform grid
  computed once per step count and harmonic count;
* the step choice (the linearised dynamics at two states, their eigenvalues): one mapped call
  and one stacked eigenvalue computation;
* the period maps (plain periods, then a Jacobian, chord steps, and a final Jacobian for the
  Floquet check): the integration runs in compiled chunks of :data:`CHUNK` steps mapped over
  the batch, the Jacobian is propagated by the chain rule through the four RK4 stages (about
  half the operations of differentiating the step whole), the first evaluation at the start
  carries the Jacobian (no separate plain period), and where the chord steps predict that the
  next residual meets the tolerance that evaluation carries the Jacobian too, so the Floquet
  check costs no extra period; results are written straight into NumPy arrays;
* the outputs along the orbit (lift, drag, ...): compiled, mapped over the batch;
* the cycle metrics: :func:`~templatedesign.verify.batch_metrics.cycle_metrics_batch`; the
  comparison itself stays per design (the same code as ``verify_design``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..lumped.form import compiled_functions
from ..model.model import Model
from .batch_metrics import cycle_metrics_batch
from .simulate import PeriodicDrive, SteadyState, _step_functions, periodic_steady_state, rk4_step
from .verification import (
    PHASE_TOLERANCE_DEG,
    VERIFY_TOLERANCE,
    Verification,
    _compare,
    _failed,
    _with_constants,
)

if TYPE_CHECKING:
    from ..design.results import DesignResult

__all__ = ["periodic_steady_states", "verify_designs"]

#: Steps of the period integrated per compiled call (the step counts 320 * 2^k are multiples).
CHUNK = 32

#: A first residual at or above this sends a design to the serial path (which first simulates
#: plain periods, as :func:`~templatedesign.verify.simulate.periodic_steady_state` does).
_FAR = 1e-1

#: The serial path simulates plain periods first from a residual at or above this; a design
#: started there whose orbit found here does not attract is handed to the serial path (whose
#: plain periods might have led elsewhere).
_TRANSIENT = 1e-3

_KERNELS: dict = {}


@dataclass
class _Kernels:
    """Compiled functions of one model for the batched period maps."""

    chunk_traj: ca.Function
    chunk_sens: ca.Function
    lin: ca.Function
    pointwise: dict
    maps: dict


def _kernels(model: Model) -> _Kernels:
    key = model.content_hash
    if key not in _KERNELS:
        _KERNELS[key] = _build_kernels(model)
    return _KERNELS[key]


def _build_kernels(model: Model) -> _Kernels:
    """RK4 steps (plain and with the state sensitivities) over :data:`CHUNK` steps, compiled.

    The same steps as :func:`~templatedesign.verify.simulate._step_functions` (the expressions
    with common subexpressions shared), compiled to C where a compiler is available (else
    interpreted, as the serial path's are then).
    """
    from ..lumped.cache import compiled_external

    steps = _step_functions(model)
    fns = compiled_functions(model)
    n, na = model.n, len(model.actuated_indices)
    x, U, p, c, h, rhs, xn = rk4_step(model)
    step = ca.Function("bstep", [x, U, p, c, h], [ca.cse(xn)])
    # the step's Jacobian applied to S by the chain rule through the four stages (the
    # derivative of the same step, at about half the operations of differentiating it whole)
    xs, us = ca.SX.sym("xs", 2 * n), ca.SX.sym("us", na)
    f = rhs(xs, us)
    stage = ca.Function("stage", [xs, us, p, c], [f, ca.jacobian(f, xs)])
    S = ca.SX.sym("S", 2 * n, 2 * n)
    f1, A1 = stage(x, U[:, 0], p, c)
    S1 = ca.mtimes(A1, S)
    f2, A2 = stage(x + h / 2 * f1, U[:, 1], p, c)
    S2 = ca.mtimes(A2, S + h / 2 * S1)
    f3, A3 = stage(x + h / 2 * f2, U[:, 1], p, c)
    S3 = ca.mtimes(A3, S + h / 2 * S2)
    f4, A4 = stage(x + h * f3, U[:, 2], p, c)
    S4 = ca.mtimes(A4, S + h * S3)
    xn_s = x + h / 6 * (f1 + 2 * f2 + 2 * f3 + f4)
    Sn = S + h / 6 * (S1 + 2 * S2 + 2 * S3 + S4)
    z = ca.vertcat(x, ca.vec(S))
    step_sens = ca.Function("bstep_sens", [z, U, p, c, h], [ca.cse(ca.vertcat(xn_s, ca.vec(Sn)))])
    chunks = [
        _broadcast(step.mapaccum(CHUNK), CHUNK, "bchunk"),
        _broadcast(step_sens.mapaccum(CHUNK), CHUNK, "bchunk_sens"),
    ]
    # the model's accelerations and outputs at CHUNK points of one design
    pointwise = {
        "bacc": fns["ddq"].map("bacc", "serial", CHUNK, [3, 4], []),
        "bout": fns["outputs"].map("bout", "serial", CHUNK, [3, 4], []),
    }
    ext = compiled_external(
        f"rk4-chunk{CHUNK}-{model.content_hash[:24]}", [*chunks, *pointwise.values()]
    )
    ext = ext or {}  # without a compiler (or where one failed) the functions run interpreted
    traj, sens = (ext.get(fn.name(), fn) for fn in chunks)
    pointwise = {name: ext.get(name, fn) for name, fn in pointwise.items()}
    lin = steps["linearised_rhs"]
    args = lin.sx_in() if lin.is_a("SXFunction") else lin.mx_in()
    dense = ca.Function("blin", args, [ca.densify(lin(*args))])
    return _Kernels(traj, sens, dense, pointwise, {})


def _broadcast(fn: ca.Function, steps: int, name: str) -> ca.Function:
    """``fn`` (a map over ``steps`` steps) with the design inputs (p, c, h) given once."""
    z = ca.MX.sym("z", fn.size_in(0))
    U = ca.MX.sym("U", fn.size_in(1))
    rest = [ca.MX.sym(f"a{i}", fn.size_in(i)[0]) for i in range(2, 5)]
    out = fn(z, U, *[ca.repmat(a, 1, steps) for a in rest])
    return ca.Function(name, [z, U, *rest], [out])


def _periods(model, sens: bool, z0, U, P, C, h) -> np.ndarray:
    """One period from ``z0`` for each design of the batch, chunk by chunk.

    ``U`` has shape (chunks, B, 3 CHUNK, na); the result (chunks, B, CHUNK, width) holds the
    state (and sensitivities) after every step.
    """
    k = _kernels(model)
    nch, B = U.shape[0], U.shape[1]
    fn = _mapped(model, ("chunk", sens, B), lambda: (k.chunk_sens if sens else k.chunk_traj).map(B))
    Z = np.empty((nch, B, CHUNK, z0.shape[1]))
    z = z0
    for j in range(nch):
        _evaluate(fn, [z, U[j], P, C, h], [Z[j]])
        z = Z[j, :, -1]
    return Z


def _mapped(model: Model, key: tuple, make) -> ca.Function:
    k = _kernels(model)
    if key not in k.maps:
        k.maps[key] = make()
    return k.maps[key]


def _evaluate(fn: ca.Function, args: Sequence[np.ndarray], outs: Sequence[np.ndarray]) -> None:
    """Evaluate ``fn`` reading ``args`` and writing ``outs`` in place (C-ordered arrays whose
    memory is the column-major layout of the CasADi arguments)."""
    buf, run = fn.buffer()
    keep = []
    for i, a in enumerate(args):
        a = np.ascontiguousarray(a, dtype=float)
        if a.size != fn.nnz_in(i):
            raise ValueError(f"{fn.name()}: argument {i} has {a.size} values, not {fn.nnz_in(i)}")
        keep.append(a)
        if a.size:  # an empty argument (a model without runtime constants) stays unset
            buf.set_arg(i, memoryview(a))
    for i, o in enumerate(outs):
        if o.size != fn.nnz_out(i) or not o.flags.c_contiguous or o.dtype != float:
            raise ValueError(f"{fn.name()}: output {i} has the wrong size or layout")
        buf.set_res(i, memoryview(o))
    run()


_GRIDS: dict = {}


def _grid(steps: int, harmonics: int) -> tuple[np.ndarray, np.ndarray]:
    """cos(k theta_m), sin(k theta_m) at the half steps theta_m = pi m / steps, m = 0..2 steps."""
    key = (steps, harmonics)
    if key not in _GRIDS:
        arg = np.outer(np.arange(2 * steps + 1) * (np.pi / steps), np.arange(harmonics + 1))
        _GRIDS[key] = (np.cos(arg), np.sin(arg))
    return _GRIDS[key]


def _stage_forces(drives: Sequence[PeriodicDrive], steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Per design the drive at the half steps (B, 2 steps + 1, na) and the stage forces in the
    layout of the ``U`` argument (B, 3 steps, na) (:func:`.simulate.drive_stage_forces`)."""
    H = drives[0].harmonics
    C, S = _grid(steps, H)
    cos = np.stack([d.cos for d in drives])
    sin = np.stack([d.sin for d in drives])
    uh = np.einsum("mk,bkj->bmj", C, cos) + np.einsum("mk,bkj->bmj", S, sin)
    B, na = len(drives), cos.shape[2]
    U = np.empty((B, steps, 3, na))
    U[:, :, 0] = uh[:, 0:-1:2]
    U[:, :, 1] = uh[:, 1::2]
    U[:, :, 2] = uh[:, 2::2]
    return uh, U.reshape(B, 3 * steps, na)


def _choose_steps(model, X0, U0, P, C, periods, min_steps: int) -> np.ndarray:
    """:func:`.simulate._choose_steps` for the batch (guesses x0 and the zero state)."""
    B, nx = X0.shape
    lin = _mapped(model, ("lin", 2 * B), lambda: _kernels(model).lin.map(2 * B))
    X = np.concatenate([X0, np.zeros_like(X0)])
    J = np.empty((2 * B, nx, nx))
    _evaluate(lin, [X, np.concatenate([U0, U0]), np.concatenate([P, P]), np.tile(C, (2, 1))], [J])
    # CasADi writes each Jacobian column-major: J[i] holds the transpose (same eigenvalues)
    lam = np.abs(np.linalg.eigvals(J)).max(axis=1).reshape(2, B).max(axis=0)
    needed = periods * lam / 0.8
    steps = np.full(B, min_steps, dtype=int)
    for i in range(B):
        while steps[i] < needed[i]:
            steps[i] *= 2
    return steps


def periodic_steady_states(
    model: Model,
    params: Sequence[Mapping[str, float]],
    drives: Sequence[PeriodicDrive],
    x0: Sequence[np.ndarray],
    *,
    min_steps: int = 320,
    transient_periods: int = 6,
    newton_iterations: int = 20,
    tol: float = 1e-9,
) -> list[SteadyState]:
    """Periodic steady states of many designs of ``model``, each under its own drive.

    Each design's orbit is the one :func:`~templatedesign.verify.simulate.periodic_steady_state`
    finds from the same start (same step count, same tolerance; the orbits agree to the
    tolerance), or, where this path does not find it, that function's own answer.

    Parameters
    ----------
    model : Model
        The model shared by the designs.
    params : sequence of mapping
        Per design, the parameter (and runtime constant) values by name.
    drives : sequence of PeriodicDrive
        Per design, the periodic actuator force [mN].
    x0 : sequence of ndarray, shape (2 n,)
        Per design, the initial guess of the state (q, dq) at t = 0.
    min_steps, transient_periods, newton_iterations, tol
        As for :func:`~templatedesign.verify.simulate.periodic_steady_state` (the transient
        periods are simulated on the serial path, where a design starts far from its orbit).

    Returns
    -------
    list of SteadyState
        In the order of the designs; ``info["batched"]`` says which path found each.
    """
    B = len(drives)
    if not (len(params) == len(x0) == B):
        raise ValueError("params, drives and x0 need one entry per design")
    out: list[SteadyState | None] = [None] * B
    if B == 0:
        return []
    nx = 2 * model.n
    names = set(model.param_names)
    P = np.stack([model.param_vector({k: v for k, v in q.items() if k in names}) for q in params])
    C = np.stack([np.atleast_1d(model.constant_vector(q)) for q in params]).reshape(B, -1)
    X0 = np.stack([np.asarray(x, float).reshape(nx) for x in x0])
    periods = np.array([d.period for d in drives], float)
    U0 = np.stack([d.cos.sum(axis=0) for d in drives])  # u(0) = sum of the cosine terms
    steps = _choose_steps(model, X0, U0, P, C, periods, min_steps)
    harm = np.array([d.harmonics for d in drives])
    serial: list[int] = []
    for s in np.unique(steps):
        for hh in np.unique(harm[steps == s]):
            idx = np.flatnonzero((steps == s) & (harm == hh))
            found = {}
            if s % CHUNK == 0:
                found = _group(
                    model, int(s), idx, drives, X0, P, C, periods, newton_iterations, tol
                )
            for i, ss in found.items():
                out[i] = ss
            serial.extend(int(i) for i in idx if i not in found)
    for i in serial:
        ss = periodic_steady_state(
            model,
            params[i],
            drives[i],
            x0=X0[i],
            min_steps=min_steps,
            transient_periods=transient_periods,
            newton_iterations=newton_iterations,
            tol=tol,
        )
        ss.info["batched"] = False
        out[i] = ss
    return out  # type: ignore[return-value]


def _group(model, steps, idx, drives, X0, P, C, periods, newton_iterations, tol):
    """Newton on the period maps of the designs ``idx`` (one step count); the found orbits."""
    nx, B = 2 * model.n, len(idx)
    eye = np.eye(nx)
    uh, U = _stage_forces([drives[i] for i in idx], steps)
    nch = steps // CHUNK
    U = np.ascontiguousarray(U.reshape(B, nch, 3 * CHUNK, -1).transpose(1, 0, 2, 3))
    h = periods[idx] / steps
    P, C = P[idx], C[idx]
    x = X0[idx].copy()
    r = np.zeros((B, nx))
    resid = np.full(B, np.inf)
    last = np.full(B, np.inf)
    Mi = np.zeros((B, nx, nx))  # period map's Jacobian minus I at the last Jacobian point
    mono = np.full((B, nx, nx), np.nan)
    fresh = np.zeros(B, bool)
    traj: list[np.ndarray | None] = [None] * B
    want_sens = np.ones(B, bool)  # the next evaluation carries the Jacobian
    final = np.zeros(B, bool)  # the next evaluation is the last (Floquet check)
    active = np.ones(B, bool)
    done = np.zeros(B, bool)
    evals = np.zeros(B, int)
    start = np.zeros(B)
    while active.any():
        for sens in (True, False):
            sel = np.flatnonzero(active & (want_sens == sens))
            if sel.size == 0:
                continue
            z0 = (
                np.concatenate([x[sel], np.tile(eye.ravel(), (sel.size, 1))], 1) if sens else x[sel]
            )
            Zc = _periods(model, sens, z0, U[:, sel], P[sel], C[sel], h[sel])
            Z = Zc.transpose(1, 0, 2, 3).reshape(sel.size, steps, -1)
            r[sel] = Z[:, -1, :nx] - x[sel]
            if sens:
                Mt = Z[:, -1, nx:].reshape(sel.size, nx, nx)  # rows: columns of the Jacobian
                mono[sel] = np.transpose(Mt, (0, 2, 1))
                Mi[sel] = mono[sel] - eye
            fresh[sel] = sens
            for j, i in enumerate(sel):
                traj[i] = Z[j, :, :nx]
        sel = np.flatnonzero(active)
        evals[sel] += 1
        resid[sel] = np.abs(r[sel]).max(axis=1)
        bad = ~np.isfinite(resid) | (evals > newton_iterations + 1)
        first = active & (evals == 1)
        start[first] = resid[first]
        bad |= first & (resid >= _FAR)
        met = active & ~bad & (resid <= tol)
        # the evaluation with the Jacobian at an orbit already found by a plain period
        finished = active & final & ~bad & (resid <= max(tol, 1e-7))
        final[:] = False
        done |= finished | (met & fresh)
        active &= ~(bad | done)
        # converged after a plain period: one more evaluation, with the Jacobian, for the
        # Floquet check (the orbit's start stays where it is)
        again = active & met & ~fresh
        final |= again
        want_sens[again] = True
        # chord steps that no longer converge fivefold: a Jacobian at the current state first
        stale = active & ~met & ~fresh & (resid > 0.2 * last)
        want_sens[stale] = True
        move = np.flatnonzero(active & ~met & ~stale)
        if move.size:
            try:
                dx = np.linalg.solve(Mi[move], -r[move][:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                dx = np.stack([_solve_or_residual(Mi[i], r[i]) for i in move])
            # the next residual, were convergence linear at the last step's rate
            ratio = np.where(np.isfinite(last[move]), resid[move] / last[move], np.inf)
            last[move] = resid[move]
            x[move] += dx
            want_sens[move] = resid[move] * ratio <= tol
    found = {}
    attracting = np.abs(np.linalg.eigvals(np.nan_to_num(mono))).max(axis=1) < 1.0 - 1e-3
    done &= attracting | (start < _TRANSIENT)
    for j in np.flatnonzero(done):
        found[int(idx[j])] = _steady_state(
            model, steps, x[j], traj[j], uh[j], P[j], C[j], periods[j], resid[j], mono[j], evals[j]
        )
    _add_outputs(model, steps, found, {int(idx[j]): j for j in np.flatnonzero(done)}, P, C)
    return found


def _solve_or_residual(M: np.ndarray, r: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.solve(M, -r)
    except np.linalg.LinAlgError:  # as the serial path does
        return r


def _steady_state(model, steps, x, X, uh, p, c, period, resid, mono, evals) -> SteadyState:
    n, nx = model.n, 2 * model.n
    h = period / steps
    floquet = float("nan")
    if np.all(np.isfinite(mono)):
        floquet = float(np.abs(np.linalg.eigvals(mono)).max())
    Xp = np.concatenate([x[None, :], X[:-1]], axis=0)
    return SteadyState(
        t=np.arange(steps) * h,
        q=Xp[:, :n].copy(),
        dq=Xp[:, n:nx].copy(),
        u=uh[0:-1:2].copy(),
        outputs={},
        period=float(period),
        converged=True,
        residual=float(resid),
        iterations=int(evals) - 1,
        steps=steps,
        info={"batched": True},
        floquet_multiplier=floquet,
    )


def _add_outputs(model, steps, found, rows, P, C) -> None:
    """The model's outputs along each found orbit (mapped calls for the group, chunk by chunk)."""
    names = list(model.output_exprs)
    if not names or not found:
        return
    keys = list(found)
    B, n, nch = len(keys), model.n, steps // CHUNK
    k = _kernels(model)

    def chunked(a):  # (B, steps, m) -> (chunks, B, CHUNK, m)
        return np.ascontiguousarray(a.reshape(B, nch, CHUNK, -1).transpose(1, 0, 2, 3))

    q = chunked(np.stack([found[i].q for i in keys]))
    dq = chunked(np.stack([found[i].dq for i in keys]))
    Pg = P[[rows[i] for i in keys]]
    Cg = C[[rows[i] for i in keys]]
    if model.outputs_with_accelerations:
        u = chunked(np.stack([found[i].u for i in keys]))
        ddq = np.empty((nch, B, CHUNK, n))
        fd = _mapped(model, ("ddq", B), lambda: k.pointwise["bacc"].map(B))
        for j in range(nch):
            _evaluate(fd, [q[j], dq[j], u[j], Pg, Cg], [ddq[j]])
    else:
        ddq = np.zeros((nch, B, CHUNK, n))
    vals = np.empty((nch, B, CHUNK, len(names)))
    fo = _mapped(model, ("outputs", B), lambda: k.pointwise["bout"].map(B))
    for j in range(nch):
        _evaluate(fo, [q[j], dq[j], ddq[j], Pg, Cg], [vals[j]])
    vals = vals.transpose(1, 0, 2, 3).reshape(B, steps, len(names))
    for j, i in enumerate(keys):
        found[i].outputs.update({nm: vals[j, :, m].copy() for m, nm in enumerate(names)})


def _metrics(model, params, states) -> list:
    """Cycle metrics of the steady states (batched; design by design where that fails)."""
    try:
        return cycle_metrics_batch(model, params, states)
    except Exception:  # the comparison computes them itself
        return [None] * len(states)


def verify_designs(
    model: Model,
    results: Sequence[DesignResult],
    *,
    tolerance: float = VERIFY_TOLERANCE,
    phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
) -> list[Verification]:
    """:func:`~templatedesign.verify.verification.verify_design` of many designs of one model.

    The periodic steady states are found together (:func:`periodic_steady_states`); each
    design's verification has the fields and verdict of its own ``verify_design``.

    Parameters
    ----------
    model : Model
    results : sequence of DesignResult
    tolerance : float
        Largest acceptable relative error.
    phase_tolerance_deg : float
        Largest acceptable phase error of a coordinate's fundamental [deg].

    Returns
    -------
    list of Verification
        In the order of ``results``.
    """
    out: list[Verification | None] = [None] * len(results)
    todo, params, drives, x0 = [], [], [], []
    for i, res in enumerate(results):
        try:
            traj = res.trajectory
            drive = PeriodicDrive.from_samples(traj["u"], traj["period"])
            start = np.concatenate([traj["q"][0], traj["dq"][0]])
            prm = _with_constants(model, res)
        except Exception as exc:  # as verify_design reports it
            out[i] = _failed(exc, tolerance, phase_tolerance_deg)
            continue
        todo.append(i)
        params.append(prm)
        drives.append(drive)
        x0.append(start)
    try:
        states = periodic_steady_states(model, params, drives, x0)
    except Exception:  # anything the batch cannot take: each design on its own
        states = [None] * len(todo)
    found = [k for k, ss in enumerate(states) if ss is not None]
    sims = dict(zip(found, _metrics(model, [params[k] for k in found], [states[k] for k in found])))
    for k, i in enumerate(todo):
        ss = states[k]
        if ss is None:
            from .verification import verify_design

            out[i] = verify_design(
                model, results[i], tolerance=tolerance, phase_tolerance_deg=phase_tolerance_deg
            )
        else:
            out[i] = _compare(
                model, results[i], params[k], ss, tolerance, phase_tolerance_deg, sims.get(k)
            )
    return out  # type: ignore[return-value]
