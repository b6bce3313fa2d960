"""The haptic force loop at a wall as a linear system: exact at the step h, and continuous.

The loop (docs/haptics.md, "The loop"): the handle and arm, a mass m (kg) held by a spring
k (N/m) with damping b (N·s/m) in total, is pushed by the force f (N) of the filter,

    m·q̈ + b·q̇ + k·q = k·q* + f,      f = −k_v·(g·q(t − T) − v_cut)

with g the handle gain ((m/s)/m), so the loop gain is the stiffness K = k_v·g (N/m) fed back
over the round trip T. In a run, time is the step count: the handle is integrated exactly
over each step with the force held (zero-order hold), and the force held over
[t_k, t_{k+1}] is the one computed from q_{k−N}, N the round trip in whole steps. With the
handle's pulse transfer function G(z) = n(z)/d(z) (force → position), the closed loop's
characteristic polynomial is

    z^N·d(z) + K·n(z)

and the loop is stable when all its N + 2 roots lie inside the unit circle. The continuous
loop has the characteristic function P(s) + K·e^{−sT}, P(s) = m·s² + b·s + k.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

__all__ = ["HandleLoop"]

#: Largest loop stiffness K (N/m) searched: a bound above it is reported as unbounded (None).
K_CEILING = 1e9
#: Relative width (of K) at which the bisection of the discrete bound stops.
K_RTOL = 1e-7
#: Largest round trip (steps) the discrete delay limit is searched to; beyond, it is reported unbounded.
N_CEILING = 4000
#: Round trips (steps) checked one by one for the delay limit; beyond, doubling and bisection.
N_SCAN = 200
#: Round trips (steps) up to which the crossing bound is confirmed by the roots.
N_CONFIRM = 120


@dataclass(frozen=True)
class HandleLoop:
    """The linear force loop of one handle at step ``h``.

    Attributes
    ----------
    mass : float
        Moving mass m (kg): the handle's m_d plus any arm mass.
    damping : float
        Total damping b (N·s/m): the arm's b_h plus the device's b_d.
    stiffness : float
        Arm stiffness k (N/m); 0 for hands off.
    g : float
        Handle gain ((m/s)/m): v_ref = g·q.
    h : float
        Communication step (s).
    """

    mass: float
    damping: float
    stiffness: float
    g: float
    h: float

    def __post_init__(self):
        for name in ("mass", "g", "h"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"handle loop {name} = {value!r} must be a finite number > 0")
        for name in ("damping", "stiffness"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"handle loop {name} = {value!r} must be a finite number >= 0")
        object.__setattr__(self, "_pulse", self._pulse_transfer())

    # -- the handle at step h -------------------------------------------------------------
    def _pulse_transfer(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, d): G(z) = n(z)/d(z), force (N) held over a step → handle position (m), exact."""
        m, b, k, h = self.mass, self.damping, self.stiffness, self.h
        a = np.array([[0.0, 1.0], [-k / m, -b / m]])
        bb = np.array([[0.0], [1.0 / m]])
        # exp of [[A, B], [0, 0]]·h holds Φ = e^{Ah} and Γ = ∫_0^h e^{As} ds·B
        aug = np.zeros((3, 3))
        aug[:2, :2], aug[:2, 2:] = a * h, bb * h
        e = expm(aug)
        phi, gamma = e[:2, :2], e[:2, 2]
        # G(z) = C (zI − Φ)^{-1} Γ with C = [1, 0]; (zI − Φ)^{-1} = adj/det
        d = np.array([1.0, -np.trace(phi), np.linalg.det(phi)])
        n = np.array([gamma[0], phi[0, 1] * gamma[1] - phi[1, 1] * gamma[0]])
        return n, d

    @property
    def pulse(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator of G(z) (m/N), highest power first."""
        return self._pulse

    def characteristic(self, k_v: float, n_steps: int) -> np.ndarray:
        """Coefficients of z^N·d(z) + K·n(z), K = k_v·g, highest power first."""
        n, d = self._pulse
        poly = np.concatenate([d, np.zeros(n_steps)])
        poly[-2:] += k_v * self.g * n
        return poly

    def spectral_radius(self, k_v: float, n_steps: int) -> float:
        """Largest root modulus of the closed loop at gain ``k_v`` (N·s/m), round trip ``n_steps``."""
        return float(np.max(np.abs(np.roots(self.characteristic(k_v, n_steps)))))

    def stable(self, k_v: float, n_steps: int) -> bool:
        """Whether every closed-loop root lies strictly inside the unit circle."""
        return self.spectral_radius(k_v, n_steps) < 1.0

    def critical_frequency(self, k_v: float, n_steps: int) -> float:
        """Frequency (Hz) of the root of largest modulus: θ/(2π·h) for the root e^{jθ}·r."""
        roots = np.roots(self.characteristic(k_v, n_steps))
        z = roots[np.argmax(np.abs(roots))]
        return abs(float(np.angle(z))) / (2 * math.pi * self.h)

    def _circle(self, theta, n_steps: int):
        """F(θ) = −e^{jNθ}·d(e^{jθ})/n(e^{jθ}): the loop stiffness K (N/m) that puts a root at e^{jθ}
        where F is real and positive."""
        n, d = self._pulse
        z = np.exp(1j * np.asarray(theta, dtype=float))
        return -np.exp(1j * n_steps * np.asarray(theta, dtype=float)) * np.polyval(d, z) / np.polyval(n, z)

    def bound(self, n_steps: int) -> tuple[float | None, float | None]:
        """(largest stable k_v in N·s/m, frequency in Hz at which the loop then oscillates), round trip
        ``n_steps``; (None, None) when no gain up to :data:`K_CEILING` makes it unstable.

        The roots move continuously with K and are inside the unit circle for K → 0+, so the
        first gain at which one reaches the circle, at e^{jθ}, is the bound: there
        z^N·d(z) + K·n(z) = 0, i.e. K = F(θ) real and positive (:meth:`_circle`). The
        crossings are the sign changes of Im F on a grid of θ in (0, π] fine enough for the
        phase N·θ, refined by Brent's method; the smallest Re F > 0 is the bound, and
        θ/(2π·h) its frequency. Where the roots are cheap (N <= :data:`N_CONFIRM`) the
        bound is confirmed by them just below and above it, and found by bisection on the
        roots (:meth:`max_stable_k_v_roots`) if that fails.
        """
        cache = self.__dict__.setdefault("_bounds", {})
        if n_steps in cache:
            return cache[n_steps]
        points = max(4000, 40 * (n_steps + 2))
        theta = np.linspace(math.pi / points, math.pi, points)
        f = self._circle(theta, n_steps)
        im = f.imag
        change = np.nonzero(np.signbit(im[:-1]) != np.signbit(im[1:]))[0]
        estimates = np.maximum(f.real[change], f.real[change + 1])
        candidates = []
        end = complex(self._circle(math.pi, n_steps))  # real at θ = π: a root at z = −1
        if end.real > 0:
            candidates.append((end.real, math.pi))
        positive = change[estimates > 0]
        if len(positive):
            # refine the crossings whose gain may be the smallest
            smallest = np.min(np.maximum(f.real[positive], 0.0))
            for i in positive:
                if min(f.real[i], f.real[i + 1]) > 1.5 * smallest + 1e-12:
                    continue
                t = brentq(lambda u: float(self._circle(u, n_steps).imag), theta[i], theta[i + 1], xtol=1e-15)
                k = float(self._circle(t, n_steps).real)
                if k > 0:
                    candidates.append((k, t))
        if not candidates or min(candidates)[0] > K_CEILING:
            cache[n_steps] = (None, None)
            return cache[n_steps]
        k, t = min(candidates)
        k_v, hz = k / self.g, t / (2 * math.pi * self.h)
        if n_steps <= N_CONFIRM and not (self.stable(k_v * (1 - 1e-6), n_steps)
                                         and not self.stable(k_v * (1 + 1e-6), n_steps)):
            k_v = self.max_stable_k_v_roots(n_steps)
            hz = None if not k_v else self.critical_frequency(k_v * (1 + 1e-6), n_steps)
        cache[n_steps] = (k_v, hz)
        return cache[n_steps]

    def max_stable_k_v(self, n_steps: int, hint: float | None = None) -> float | None:
        """Largest k_v (N·s/m) such that the loop is stable for every gain in (0, k_v) (:meth:`bound`)."""
        return self.bound(n_steps)[0]

    def max_stable_k_v_roots(self, n_steps: int, hint: float | None = None) -> float | None:
        """:meth:`max_stable_k_v` by the roots alone, a slower second method.

        A geometric scan from small gains finds the first unstable gain (so a later
        stable interval is never mistaken for the bound), then bisection narrows it to
        :data:`K_RTOL`. ``hint`` (N·s/m), e.g. the continuous bound, starts the fine
        scan near the answer. None when the loop is stable up to :data:`K_CEILING`.
        """
        k_max = K_CEILING / self.g
        lo = 1e-6 * max(self.stiffness, self.damping / self.h, self.mass / self.h ** 2) / self.g
        if not self.stable(lo, n_steps):
            return 0.0
        # coarse below the hint (x2), fine above it (x1.1): the first unstable grid gain
        start = lo if hint is None or not math.isfinite(hint) else max(lo, 0.5 * hint)
        k = lo
        while k * 2 < start and self.stable(k * 2, n_steps):
            k *= 2
        lo = k
        factor = 1.1
        hi = lo * factor
        while self.stable(hi, n_steps):
            lo = hi
            hi *= factor
            if hi > k_max:
                return None
        while hi - lo > K_RTOL * hi:
            mid = 0.5 * (lo + hi)
            if self.stable(mid, n_steps):
                lo = mid
            else:
                hi = mid
        return lo

    def oscillation_hz(self, k_v: float, n_steps: int) -> float:
        """Frequency (Hz) of the root of largest modulus just above gain ``k_v`` (by the roots)."""
        return self.critical_frequency(k_v * (1 + 1e-6), n_steps)

    def delay_independent_k_v(self) -> float:
        """Largest k_v (N·s/m) stable at every round trip of whole steps: K·|G(e^{jθ})| < 1 for all θ.

        The small-gain bound 1/(g·max_θ |G(e^{jθ})|); above it, some round trip makes the loop
        unstable (the phase z^{−N} takes every value as N grows), below it none does.
        """
        n, d = self._pulse
        theta = np.linspace(0.0, math.pi, 20001)
        z = np.exp(1j * theta)
        with np.errstate(divide="ignore", invalid="ignore"):  # hands off: a pole at z = 1
            gain = np.abs(np.polyval(n, z) / np.polyval(d, z))
        if not np.all(np.isfinite(gain)):
            return 0.0
        i = int(np.argmax(gain))
        if 0 < i < len(theta) - 1:
            from scipy.optimize import minimize_scalar

            res = minimize_scalar(lambda t: -abs(np.polyval(n, np.exp(1j * t)) / np.polyval(d, np.exp(1j * t))),
                                  bounds=(theta[i - 1], theta[i + 1]), method="bounded",
                                  options={"xatol": 1e-12})
            peak = max(gain[i], -res.fun)
        else:
            peak = gain[i]
        return 1.0 / (self.g * peak)

    def delay_limit_steps(self, k_v: float) -> int | None:
        """Largest round trip N (steps) such that gain ``k_v`` is stable at every round trip 0..N.

        None when the limit is unbounded (``k_v`` at or below the delay-independent bound) or
        beyond :data:`N_CEILING`; −1 when the loop is unstable already without delay. Every N
        up to :data:`N_SCAN` is checked in turn; beyond it the first unstable N is found by
        doubling and bisection, which assumes that stability, once lost, does not return
        before it (docs/haptics.md).
        """
        if k_v <= self.delay_independent_k_v():
            return None

        def stable(n):
            k = self.max_stable_k_v(n)
            return k is None or k_v < k

        for n in range(min(N_SCAN, N_CEILING) + 1):
            if not stable(n):
                return n - 1
        lo, hi = N_SCAN, 2 * N_SCAN
        while stable(hi):
            lo, hi = hi, 2 * hi
            if lo >= N_CEILING:
                return None
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if stable(mid):
                lo = mid
            else:
                hi = mid
        return lo

    # -- continuous loop --------------------------------------------------------------------
    def _p(self, w):
        return self.stiffness - self.mass * w ** 2 + 1j * self.damping * w

    def delay_independent_k_v_continuous(self) -> float:
        """min_ω |P(jω)| / g (N·s/m): below it the continuous loop is stable at every delay."""
        m, b, k = self.mass, self.damping, self.stiffness
        x = k / m - b * b / (2 * m * m)  # ω² of the minimum of |P(jω)|², if positive
        if x <= 0:
            return k / self.g
        return math.sqrt((k - m * x) ** 2 + b * b * x) / self.g

    def _phase(self, w: float, delay: float) -> float:
        """arg P(jω) in [0, 2π) plus ω·T (rad); increasing in ω for b > 0."""
        p = self._p(w)
        return math.atan2(p.imag, p.real) % (2 * math.pi) + w * delay

    def max_stable_k_v_continuous(self, delay: float) -> tuple[float | None, float | None]:
        """(k_v bound in N·s/m, its frequency in Hz) of the continuous loop with round trip ``delay`` (s).

        A root crosses the imaginary axis at jω when P(jω) = −K·e^{−jωT}: the phase
        condition arg P(jω) + ωT = π + 2πn gives one frequency ω_n per n (the phase grows
        with ω), |P(jω_n)| the gains; the smallest gain is the bound (the loop is stable at
        K = 0+). (None, None) when no crossing exists (T = 0: the phase of P stays below π).
        """
        if delay <= 0 or self.damping <= 0 and self.stiffness > 0:
            return None, None
        m, b, k = self.mass, self.damping, self.stiffness
        # |P(jω)| is smallest at ω_min (0 when the arm is damped enough), and grows beyond it
        x = k / m - b * b / (2 * m * m)
        w_min = math.sqrt(x) if x > 0 else 0.0
        best, best_w = None, None
        n = 0
        w_lo = 1e-12
        while True:
            level = math.pi * (2 * n + 1)
            w_hi = max(2 * w_lo, 1.0)
            while self._phase(w_hi, delay) < level:
                w_hi *= 2
            w = brentq(lambda u: self._phase(u, delay) - level, w_lo, w_hi, xtol=1e-13, rtol=1e-13)
            gain = abs(self._p(w)) / self.g
            if best is None or gain < best:
                best, best_w = gain, w
            if w > w_min and gain > best:
                break
            if w > w_min and n > 0:
                break
            w_lo = w
            n += 1
        return best, best_w / (2 * math.pi)

    def delay_limit_continuous(self, k_v: float) -> float | None:
        """Largest round trip T (s) at which the continuous loop with ``k_v`` is stable; None: any T.

        At |P(jω)| = K (one or more frequencies) the first crossing delay is
        T = (π − arg P(jω) mod 2π)/ω; the smallest over those frequencies is the limit.
        """
        if k_v <= self.delay_independent_k_v_continuous():
            return None
        big_k = k_v * self.g
        m, b, k = self.mass, self.damping, self.stiffness
        # |P(jω)|² = K²: a quadratic in x = ω²: m²x² + (b² − 2km)x + k² − K² = 0
        roots = np.roots([m * m, b * b - 2 * k * m, k * k - big_k * big_k])
        limits = []
        for x in roots:
            if abs(x.imag) > 1e-9 * max(1.0, abs(x)) or x.real <= 0:
                continue
            w = math.sqrt(x.real)
            p = self._p(w)
            phi = math.atan2(p.imag, p.real) % (2 * math.pi)
            limits.append(((math.pi - phi) % (2 * math.pi)) / w)
        return min(limits) if limits else None
