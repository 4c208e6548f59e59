"""The version of this package and of the libraries a result was computed with."""

from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("templatedesign")
except PackageNotFoundError:  # pragma: no cover
    __version__ = "0+unknown"


def versions() -> dict[str, str]:
    """Library, CasADi, IPOPT (as bundled with CasADi) and NumPy versions of this run."""
    import casadi
    import numpy as np

    return {
        "templatedesign": __version__,
        "casadi": casadi.__version__,
        "ipopt": f"bundled with casadi {casadi.__version__} (linear solver mumps)",
        "numpy": np.__version__,
        "python": platform.python_version(),
    }
