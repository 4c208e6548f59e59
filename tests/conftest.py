import os
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("TEMPLATEDESIGN_CACHE", tempfile.mkdtemp(prefix="templatedesign-cache-"))

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

# No test asserts wall-clock time: hypothesis's per-example deadline is off for every property test
settings.register_profile("templatedesign", deadline=None)
settings.load_profile("templatedesign")


@pytest.fixture(scope="session")
def sdab():
    from templatedesign.models import flapping_wing

    return flapping_wing("sdab")


@pytest.fixture(scope="session")
def sdab_template(sdab):
    from templatedesign import simulated_template

    return simulated_template(
        sdab,
        sdab.initial_params(),
        frequency_hz=160.0,
        force_amplitude=75.0,
        knots=80,
        peak_to_peak={"phi": np.radians(90), "psi": np.radians(140)},
    )


@pytest.fixture(scope="session")
def sdab_problem(sdab):
    """One compiled SDAB problem shared by the session's cold solves (a cold solve's result
    depends on its spec alone: tests/test_pipeline.py); a test that warm-starts
    (``warm=True``) or changes a problem builds its own."""
    from templatedesign.design.settings import Structure
    from templatedesign.design.solve import DesignProblem

    return DesignProblem(sdab, Structure())


@pytest.fixture(scope="session")
def sdab_result(sdab_problem, sdab_template):
    from templatedesign.design.results import DesignSpec

    return sdab_problem.solve(DesignSpec(template=sdab_template))
