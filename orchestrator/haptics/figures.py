"""summary.json's haptic figures (docs/haptics.md): per robot, from the layer's bus columns,
block by block in bounded memory like the rest of the summary (orchestrator.summary)."""
from __future__ import annotations

import math

import numpy as np

from ..units import COLUMN, SIGNALS
from .layer import COLUMNS, configs

_REQ, _FELT, _E, _DISS = (len(SIGNALS) + i for i in range(len(COLUMNS)))


def _f(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


class HapticFigures:
    """Running figures of every robot's device and passivity layer, forces in N, energies in J,
    speeds in m/s; the shares and sums over the rows from ``start_delay`` on."""

    def __init__(self, scenario):
        self.cfgs = configs(scenario)
        n = len(self.cfgs)
        self.f_max = np.array([c.device.f_max for c in self.cfgs])
        self.k_v = scenario.filter.k_v
        self.rows = 0
        self.missing = False  # rows without the layer's columns (a summary rebuilt from signals.csv)
        self._peak_req = np.zeros(n)
        self._peak_felt = np.zeros(n)
        self._saturated = np.zeros(n, dtype=np.int64)
        self._e_min = np.full(n, np.inf)
        self._e_last = np.zeros(n)
        self._diss = np.zeros(n)
        # sums in extended precision: a summary rebuilt from signals.csv sums the same rows in
        # other blocks, and must give the same figures to the last bit
        self._dev_sq = np.zeros(n, dtype=np.longdouble)
        self._v_sum = np.zeros(n, dtype=np.longdouble)
        self._v_sq = np.zeros(n, dtype=np.longdouble)

    def update(self, rows: np.ndarray, active: np.ndarray) -> None:
        """Take m rows (m, n_robots, columns) of which ``active`` (m,) count."""
        if rows.shape[2] <= _DISS:
            self.missing = True
            return
        self._e_min = np.minimum(self._e_min, rows[:, :, _E].min(axis=0))
        self._e_last = rows[-1, :, _E]
        self._diss = rows[-1, :, _DISS]
        if not active.any():
            return
        a = rows[active]
        req, felt = a[:, :, _REQ], a[:, :, _FELT]
        self._peak_req = np.maximum(self._peak_req, np.abs(req).max(axis=0))
        self._peak_felt = np.maximum(self._peak_felt, np.abs(felt).max(axis=0))
        self._saturated += np.count_nonzero(np.abs(req) > self.f_max, axis=0)
        v_ref, v_new = a[:, :, COLUMN["v_ref"]], a[:, :, COLUMN["v_new"]]
        lvca = -self.k_v * (v_ref - v_new)  # the paper's force, no network, no device
        self._dev_sq += ((felt - lvca) ** 2).astype(np.longdouble).sum(axis=0)
        self._v_sum += v_ref.astype(np.longdouble).sum(axis=0)
        self._v_sq += (v_ref**2).astype(np.longdouble).sum(axis=0)
        self.rows += len(a)

    def robot(self, i: int) -> dict:
        """robots.<name>.haptic of summary.json."""
        c = self.cfgs[i]
        out = {"passivity": c.passivity, "device": c.device.name, "f_max": _f(c.device.f_max)}
        if self.missing:
            out["note"] = "the layer's columns were not in the rows summarised (a summary rebuilt from signals)"
            return out
        n = self.rows
        out.update({
            "peak_requested_force": _f(self._peak_req[i]) if n else None,
            "peak_felt_force": _f(self._peak_felt[i]) if n else None,
            "saturated_share": _f(self._saturated[i] / n) if n else None,
            "observed_energy_min": _f(self._e_min[i]),
            "observed_energy_final": _f(self._e_last[i]),
            "energy_dissipated": _f(self._diss[i]),
            "force_minus_lvca_rms": _f(math.sqrt(float(self._dev_sq[i] / n))) if n else None,
            "v_ref_mean": _f(float(self._v_sum[i] / n)) if n else None,
            "v_ref_rms": _f(math.sqrt(float(self._v_sq[i] / n))) if n else None,
        })
        return out

    @staticmethod
    def note() -> str:
        return ("N and J, from start_delay on: force_requested is what reached the device, force_felt what it "
                "rendered (saturated at f_max, then the passivity controller); observed energy >= 0 is the "
                "port's passivity; force_minus_lvca_rms is the RMS of force_felt - (-k_v (v_ref - v_new)); "
                "docs/haptics.md")
