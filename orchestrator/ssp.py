"""SSP 1.0 export of a scenario, and the loaders of the FMI tools that run it.

See :func:`export_ssp`. ecospy and libcosimpy are optional (the ``cosim``
extra); nothing in the core imports this module.
"""
from __future__ import annotations

import ctypes
import sys
from pathlib import Path


def load_ecospy():
    """Import ecospy, preloading the libtbb.so.12 its libecosc.so needs.

    The ``tbb`` wheel installs the library into ``<prefix>/lib``, which the
    dynamic loader does not search; loaded once with RTLD_GLOBAL, it
    satisfies libecosc.so's dependency.

    Raises
    ------
    ImportError
        When ecospy is not installed, or its library still cannot be loaded
        (the message says which).
    """
    if "ecospy" not in sys.modules:
        for folder in (Path(sys.prefix) / "lib", Path(sys.base_prefix) / "lib"):
            candidate = folder / "libtbb.so.12"
            if candidate.is_file():
                ctypes.CDLL(str(candidate), mode=ctypes.RTLD_GLOBAL)
                break
    try:
        import ecospy
    except OSError as error:  # a shared library is missing
        raise ImportError(f"ecospy is installed but its library cannot be loaded ({error}); "
                          "install the `tbb` wheel (pip install -e '.[cosim]')") from error
    return ecospy
