"""Test helpers."""

import numpy as np

#: Seconds after which a test gives up on a subprocess or on waiting for something to happen: a
#: guard against a hang (a test that would otherwise never end), not a time limit. No test asserts
#: how long anything takes (speed is measured in benchmarks/, against baselines run in the same
#: process); this is far above any run on a loaded machine, and a wait ends as soon as what it
#: waits for happens.
HANG_GUARD_S = 1800.0


def random_designs(model, rng, count):
    """Designs drawn log-uniformly inside the model's bounds (uniform when the bound is 0)."""
    out = []
    for _ in range(count):
        d = {}
        for p in model.parameters:
            lo, hi = p.lower, p.upper
            if lo == hi:  # a parameter fixed by default still varies across designs
                lo, hi = 0.5 * lo, 2.0 * hi
            if lo > 0:
                d[p.name] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            else:
                d[p.name] = float(rng.uniform(lo, hi))
        out.append(d)
    return out


def drive_through_cubic(b, coordinate="x", *, force_scale=50.0, max_displacement=100.0):
    """Declare the test oscillators' actuator on ``coordinate`` and the time scale ``delta``.

    The actuator's mass and stiffness are the constants ``m_act``, ``k_act``, its transmission
    the cubic one of the parameters ``tau1``, ``tau2`` (all declared by the caller).
    """
    from templatedesign import Actuator, CubicTransmission

    b.actuator(
        coordinate,
        Actuator(
            mass="m_act",
            stiffness="k_act",
            max_displacement=max_displacement,
            force_scale=force_scale,
            transmission=CubicTransmission("tau1", "tau2"),
        ),
    )
    b.time_scale("delta")


def cyclic_pattern(N: int, n: int):
    """Rows and columns (coordinate-major) of the periodic block-tridiagonal pattern of ``n``
    coordinates at ``N`` knots: each knot's rows couple the knots before and after it."""
    import numpy as np

    rows, cols = [], []
    for k in range(N):
        for j in range(n):
            for kk in (k - 1, k, k + 1):
                for jj in range(n):
                    rows.append(j * N + k)
                    cols.append(jj * N + kk % N)
    return np.array(rows), np.array(cols)
