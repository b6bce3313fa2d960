"""LVCA: collision avoidance acting on the linear velocity only.

The filter of ``docs/method.md`` (S. Garcia, INAUT): each operator's
linear reference v_ref is cut to v_new so that no pair of robots collides
within the horizon tau; the angular reference passes untouched, and the cut
is fed back to the operator as a haptic force (paper eq. 14).

- :func:`lvca_filter` - the fast call (one snapshot in, v_new out);
- :func:`lvca_filter_diagnostics` - the same plus situations, bounds,
  binding neighbours and forces (:class:`FilterDiagnostics`);
- :func:`lvca_filter_safe` - the safe variant: the paper's cut plus a last-resort
  stopping bound on the footprints and a hold (:class:`Braking`, :class:`HoldState`);
- :func:`haptic_force` - f = -k_v (v_ref - v_new), N;
- :class:`Obstacles` - static circles and segments (a polygon is its edges);
- :mod:`lvca.geometry` - the closed-form velocity-obstacle geometry, and
  :mod:`lvca.reference` - the readable numpy reference of the kernel.

One C kernel (``lvca/csrc``, the extension ``lvca._kernel``) computes the
filter; no FMI here.
"""
from .errors import InputError
from .filter import (
    FilterDiagnostics,
    Situation,
    haptic_force,
    lvca_filter,
    lvca_filter_diagnostics,
)
from .geometry import contact_time, ray_entry, vo_contains
from .obstacles import Obstacles
from .safe import Braking, HoldState, SafeDiagnostics, lvca_filter_safe, lvca_filter_safe_diagnostics

__all__ = [
    "Braking",
    "FilterDiagnostics",
    "HoldState",
    "InputError",
    "Obstacles",
    "SafeDiagnostics",
    "Situation",
    "contact_time",
    "haptic_force",
    "lvca_filter",
    "lvca_filter_diagnostics",
    "lvca_filter_safe",
    "lvca_filter_safe_diagnostics",
    "ray_entry",
    "vo_contains",
]
