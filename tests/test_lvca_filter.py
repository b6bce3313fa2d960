"""lvca.lvca_filter and friends: the spec's worked checks, the edges, the errors."""
from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import lvca
from lvca import Situation, reference
from lvca.filter import _checked

ROOT = Path(__file__).resolve().parents[1]
PI = math.pi


def two(p_j, theta_i, theta_j, v_i, v_j, v_ref=(0.5, 0.5), tau=5.0, r=0.5, v_max=0.5):
    """Arguments for robot i at the origin and robot j at p_j."""
    return ([[0.0, 0.0], list(p_j)], [theta_i, theta_j], [v_i, v_j], list(v_ref), r, v_max, tau)


#: v_new three ways: the kernel's filter, its unpruned diagnostics, and the
#: numpy reference (lvca.reference), which the kernel must equal bit for bit
WAYS = {
    "filter": lvca.lvca_filter,
    "diagnostics": lambda *args: lvca.lvca_filter_diagnostics(*args).v_new,
    "reference": lambda *args: reference.diagnose(*_checked(*args))[3],
}


@pytest.fixture(params=WAYS)
def way(request):
    return request.param


def run(way, *args):
    return WAYS[way](*args)


class TestWorkedChecks:
    """docs/method.md, "Worked checks": R = 1 m, tau = 5 s, kernel and reference."""

    def test_head_on_in_in(self, way):
        args = two((3.0, 0.0), 0.0, PI, 0.5, 0.5)
        assert run(way, *args).tolist() == [0.2, 0.2]
        d = lvca.lvca_filter_diagnostics(*args)
        assert d.situation[0, 1] == Situation.IN_IN and d.situation[1, 0] == Situation.IN_IN
        assert d.pair_bound[0, 1] == 0.2 and d.pair_bound[1, 0] == 0.2

    def test_static_obstacle_in_out(self, way):
        args = two((3.0, 0.0), 0.0, PI, 0.5, 0.0)
        assert run(way, *args).tolist() == [0.4, 0.5]
        d = lvca.lvca_filter_diagnostics(*args)
        assert d.situation[0, 1] == Situation.IN_OUT and d.situation[1, 0] == Situation.OUT_IN
        assert d.binding.tolist() == [1, -1]

    def test_parallel_out_out(self, way):
        args = two((0.0, 2.0), 0.0, 0.0, 0.5, 0.5)
        assert run(way, *args).tolist() == [0.5, 0.5]
        d = lvca.lvca_filter_diagnostics(*args)
        assert d.situation[0, 1] == Situation.OUT_OUT and d.binding.tolist() == [-1, -1]


class TestEdges:
    def test_no_robots(self, way):
        out = run(way, np.empty((0, 2)), [], [], [], 0.5, 0.5, 5.0)
        assert out.shape == (0,) and out.dtype == float
        d = lvca.lvca_filter_diagnostics([], [], [], [], 0.5, 0.5, 5.0, k_v=25.0)
        assert d.situation.shape == (0, 0) and d.v_new.shape == (0,) and d.force.shape == (0,)
        with pytest.raises(ValueError, match="radius"):
            run(way, np.empty((0, 2)), [], [], [], -1.0, 0.5, 5.0)

    def test_one_robot_is_only_limited_by_v_max(self, way):
        assert run(way, [[1.0, 2.0]], [0.3], [0.1], [0.4], 0.5, 0.5, 5.0).tolist() == [0.4]
        assert run(way, [[1.0, 2.0]], [0.3], [0.1], [-0.9], 0.5, 0.5, 5.0).tolist() == [-0.5]

    def test_zero_command_gives_zero(self, way):
        out = run(way, *two((2.0, 0.0), 0.0, PI, 0.5, 0.5, v_ref=(0.0, -0.0)))
        assert out.tolist() == [0.0, 0.0] and not np.signbit(out).any()

    def test_v_max_zero_stops(self, way):
        assert run(way, *two((9.0, 0.0), 0.0, 0.0, 0.0, 0.0, v_max=0.0)).tolist() == [0.0, 0.0]

    def test_both_at_rest_facing_each_other(self, way):
        # out-out at equal speeds (0 = 0): the lower index is the obstacle and
        # robot 1 adapts in ray mode, entering the cap at (3 - 1) / 5
        args = two((3.0, 0.0), 0.0, PI, 0.0, 0.0)
        assert run(way, *args).tolist() == pytest.approx([0.5, 0.4], abs=1e-15)
        assert lvca.lvca_filter_diagnostics(*args).situation[0, 1] == Situation.OUT_OUT

    def test_reversing_toward_an_obstacle(self, way):
        # robot 0 faces away (theta = pi) from robot 1 at rest and reverses toward it
        out = run(way, *two((3.0, 0.0), PI, 0.0, -0.3, 0.0, v_ref=(-0.5, 0.5)))
        assert out[0] == pytest.approx(-0.4, abs=1e-12) and out[1] == 0.5

    def test_reversing_against_the_motion_is_free_in_in(self, way):
        # in-in, but robot 0 commands the other sign: paper eqs. 8-9 leave it free
        out = run(way, *two((3.0, 0.0), 0.0, PI, 0.5, 0.5, v_ref=(-0.5, 0.5)))
        assert out.tolist() == [-0.5, 0.2]

    def test_touching_robots_use_the_overlap_rule(self, way):
        args = two((1.0, 0.0), 0.0, 0.0, 0.0, 0.3)  # |p| = R exactly, j moves away at 0.3
        assert lvca.lvca_filter_diagnostics(*args).situation[0, 1] == Situation.OVERLAP
        assert run(way, *args).tolist() == pytest.approx([0.3, 0.5])

    def test_overlap_toward_the_other_stops_away_is_free(self, way):
        assert run(way, *two((0.5, 0.0), 0.0, 0.0, 0.0, 0.0)).tolist() == [0.0, 0.5]
        assert run(way, *two((0.5, 0.0), PI, PI, 0.0, 0.0)).tolist() == [0.5, 0.0]

    def test_coincident_robots_use_their_own_heading(self, way):
        # p = 0: each takes its heading as the direction to the other
        args = ([[1.0, 1.0], [1.0, 1.0]], [0.0, PI / 2], [0.0, 0.3], [0.5, 0.5], 0.5, 0.5, 5.0)
        out = run(way, *args)
        # robot 0 along +x: v_j . x_hat = 0.3 cos(pi/2) ~ 0; robot 1 along +y: v_i = 0
        assert out[0] == pytest.approx(0.0, abs=1e-15) and out[1] == 0.0

    def test_tangent_heading_counts_as_heading_toward(self, way):
        # j at (3, 1), R = 1: the x axis is tangent to D(p, R), and v_i = (0.5, 0) exactly
        args = two((3.0, 1.0), 0.0, 0.0, 0.5, 0.0, tau=10.0)
        assert lvca.lvca_filter_diagnostics(*args).situation[0, 1] == Situation.IN_OUT
        assert run(way, *args)[0] == pytest.approx(0.3, abs=1e-12)  # L / tau = 3 / 10

    def test_infinite_horizon(self, way):
        inf = math.inf
        assert run(way, *two((3.0, 0.0), 0.0, PI, 0.5, 0.5, tau=inf)).tolist() == [0.0, 0.0]
        assert run(way, *two((3.0, 0.0), 0.0, PI, 0.5, 0.0, tau=inf)).tolist() == [0.0, 0.5]
        assert run(way, *two((0.0, 2.0), 0.0, 0.0, 0.5, 0.5, tau=inf)).tolist() == [0.5, 0.5]
        # following a robot that drives away at 0.3 m/s: not faster than it
        out = run(way, *two((3.0, 0.0), 0.0, 0.0, 0.3, 0.3, tau=inf))
        assert out == pytest.approx([0.3, 0.5], abs=1e-12)

    def test_strided_views_from_a_bus(self, way):
        rng = np.random.default_rng(3)
        n = 6
        bus = np.zeros((n, 11))
        bus[:, 0:2] = rng.uniform(-2, 2, (n, 2))
        bus[:, 2] = rng.uniform(-PI, PI, n)
        bus[:, 3] = rng.uniform(0, 0.5, n)
        bus[:, 5] = 0.5
        radius = np.asarray(0.5)  # the orchestrator passes 0-d arrays
        views = (bus[:, 0:2], bus[:, 2], bus[:, 3], bus[:, 5], radius, np.asarray(0.5), 5.0)
        copies = tuple(np.array(a) for a in views[:6]) + (5.0,)
        assert not views[0].flags.c_contiguous
        assert np.array_equal(run(way, *views), run(way, *copies))

    def test_lists_and_per_robot_radii(self, way):
        out = run(way, [[0, 0], [3, 0]], [0, PI], [0.5, 0.5], [0.5, 0.5], [0.4, 0.6], [0.5, 0.5], 5)
        assert out.tolist() == [0.2, 0.2]


class TestInputErrors:
    N_VALUES = (3, 60)  # the kernel visits all pairs, or a grid

    @staticmethod
    def args(n):
        rng = np.random.default_rng(0)
        return [rng.uniform(-5, 5, (n, 2)), rng.uniform(-3, 3, n), rng.uniform(0, 0.5, n),
                np.full(n, 0.5), np.full(n, 0.5), np.full(n, 0.5), 5.0]

    @pytest.mark.parametrize("n", N_VALUES)
    @pytest.mark.parametrize("field, index, value", [
        (0, (2, 1), math.nan), (0, (1, 0), math.inf), (1, (1,), math.nan), (2, (2,), -math.inf),
        (3, (0,), math.nan), (4, (1,), math.nan), (5, (2,), math.inf),
    ])
    def test_non_finite_names_field_and_robot(self, n, field, index, value):
        args = self.args(n)
        args[field][index] = value
        name = ("positions", "headings", "speeds", "v_ref", "radius", "v_max")[field]
        with pytest.raises(lvca.InputError) as err:
            lvca.lvca_filter(*args)
        message = str(err.value)
        assert f"{name}[{', '.join(map(str, index))}]" in message and f"robot {index[0]}" in message
        assert isinstance(err.value, ValueError)
        with pytest.raises(ValueError, match=rf"{name}\["):
            lvca.lvca_filter_diagnostics(*args)

    @pytest.mark.parametrize("n", N_VALUES)
    def test_scalar_radius_and_v_max_checked(self, n):
        args = self.args(n)
        for field, value, words in ((4, 0.0, "radius must be > 0"), (4, math.nan, "finite"),
                                    (5, -0.1, "v_max must be >= 0"), (5, math.inf, "finite")):
            bad = list(args)
            bad[field] = value
            with pytest.raises(ValueError, match=words):
                lvca.lvca_filter(*bad)

    @pytest.mark.parametrize("n", N_VALUES)
    def test_per_robot_radius_must_be_positive(self, n):
        args = self.args(n)
        args[4][1] = -0.5
        with pytest.raises(ValueError, match=r"radius\[1\] = -0.5 \(robot 1\)"):
            lvca.lvca_filter(*args)

    @pytest.mark.parametrize("tau", [0.0, -1.0, math.nan, -math.inf, "soon"])
    def test_tau_must_be_positive(self, tau):
        args = self.args(3)
        args[6] = tau
        with pytest.raises(ValueError, match="tau"):
            lvca.lvca_filter(*args)

    @pytest.mark.parametrize("field, shape", [(1, (3,)), (2, (5,)), (3, (4, 1)), (4, (3,)), (5, (2, 2))])
    def test_mismatched_shapes_give_both(self, field, shape):
        args = self.args(4)
        args[field] = np.zeros(shape)
        with pytest.raises(ValueError) as err:
            lvca.lvca_filter(*args)
        assert str(shape) in str(err.value) and "(4, 2)" in str(err.value)

    def test_positions_must_be_n_by_2(self):
        args = self.args(4)
        args[0] = np.zeros((4, 3))
        with pytest.raises(ValueError, match=r"\(n, 2\).*\(4, 3\)"):
            lvca.lvca_filter(*args)

    @pytest.mark.parametrize("field", range(6))
    def test_bool_arrays_are_refused(self, field):
        args = self.args(4)
        args[field] = np.ones(np.shape(args[field]), dtype=bool)
        name = ("positions", "headings", "speeds", "v_ref", "radius", "v_max")[field]
        with pytest.raises(lvca.InputError, match=rf"^{name} must be real numbers.*booleans"):
            lvca.lvca_filter(*args)
        with pytest.raises(lvca.InputError, match=rf"^{name} "):
            lvca.lvca_filter_diagnostics(*args)

    @pytest.mark.parametrize("field", range(6))
    def test_object_arrays_are_refused(self, field):
        args = self.args(4)
        args[field] = np.asarray(args[field], dtype=object)  # even when the objects are floats
        name = ("positions", "headings", "speeds", "v_ref", "radius", "v_max")[field]
        with pytest.raises(lvca.InputError, match=rf"^{name} must be real numbers.*objects"):
            lvca.lvca_filter(*args)

    def test_complex_positions_are_refused(self):
        args = self.args(4)
        args[0] = args[0] + 0j  # a zero imaginary part too: numpy would drop it silently
        with pytest.raises(lvca.InputError, match=r"^positions must be real numbers.*complex"):
            lvca.lvca_filter(*args)
        args[0] = [[1 + 2j, 0], [3, 0], [0, 3], [3, 3]]
        with pytest.raises(lvca.InputError, match=r"^positions "):
            lvca.lvca_filter(*args)

    @pytest.mark.parametrize("tau", ["5", "5.0", b"5", True, np.True_, 5 + 0j, None, [5.0], np.array([5.0])])
    def test_tau_must_be_a_real_number(self, tau):
        args = self.args(3)
        args[6] = tau
        with pytest.raises(lvca.InputError, match=r"^tau must be a number of seconds"):
            lvca.lvca_filter(*args)
        with pytest.raises(lvca.InputError, match=r"^tau "):
            lvca.lvca_filter_diagnostics(*args)

    def test_real_numbers_of_other_kinds_are_fine(self):
        args = self.args(5)
        expected = lvca.lvca_filter(*args)
        other = [args[0].astype(np.float32).astype(">f8"), args[1].tolist(), args[2].astype(">f8"),
                 np.full(5, 1, dtype=np.int16) / 2, np.float64(0.5), np.asarray(0.5, dtype=np.float32),
                 np.int64(5)]
        assert lvca.lvca_filter(*other).tolist() == lvca.lvca_filter(
            args[0].astype(np.float32).astype(float), *args[1:]).tolist()
        assert lvca.lvca_filter(*args[:6], 5).tobytes() == expected.tobytes()
        assert lvca.lvca_filter(*args[:6], np.float64(5.0)).tobytes() == expected.tobytes()

    def test_huge_ints_are_refused_not_overflowed(self):
        args = self.args(3)
        args[6] = 10 ** 400
        with pytest.raises(lvca.InputError, match="tau"):
            lvca.lvca_filter(*args)
        args = self.args(3)
        args[2] = [0, 10 ** 400, 0]
        with pytest.raises(lvca.InputError, match="speeds"):
            lvca.lvca_filter(*args)


def test_too_many_robots_for_the_kernel():
    from numpy.lib.stride_tricks import as_strided

    n = 2**28 + 5  # views of one value: no memory
    z = as_strided(np.zeros(1), shape=(n,), strides=(0,))
    P = as_strided(np.zeros(2), shape=(n, 2), strides=(0, 8))
    with pytest.raises(lvca.InputError, match=r"positions has 268435461 rows"):
        lvca.lvca_filter(P, z, z, z, 0.5, 0.5, 5.0)


class TestFastPath:
    """Float64 arrays go straight to the kernel; everything else through _checked."""

    def test_float64_arrays_and_floats_are_the_fast_kind(self):
        args = TestInputErrors.args(4)
        assert lvca.filter._solve(*args) is not None
        assert lvca.filter._solve(*args[:4], np.asarray(0.5), np.full(4, 0.5), 5) is not None

    @pytest.mark.parametrize("field, value", [(0, [[0.0, 0.0]] * 4), (2, np.zeros(4, dtype=np.float32)),
                                              (4, np.float32(0.5)), (3, np.zeros(4, dtype=bool)),
                                              (6, "5"), (6, True), (1, np.zeros(4)[::-1].astype(">f8"))])
    def test_other_kinds_leave_the_fast_path(self, field, value):
        args = TestInputErrors.args(4)
        args[field] = value
        assert lvca.filter._solve(*args) is None

    def test_bad_values_leave_the_fast_path(self):
        for field, index in ((0, (1, 1)), (1, (2,)), (4, (3,)), (5, (0,))):
            args = TestInputErrors.args(4)
            args[field][index] = math.nan
            assert lvca.filter._solve(*args) is None
        args = TestInputErrors.args(4)
        assert lvca.filter._solve(*args[:4], 0.0, 0.5, 5.0) is None
        assert lvca.filter._solve(*args[:4], 0.5, -1e-300, 5.0) is None
        assert lvca.filter._solve(*args[:6], -math.inf) is None


class TestNoWarnings:
    """Overflowing inputs give IEEE results silently (issue 9): no numpy warning."""

    HUGE = ([[0.0, 0.0], [1e300, -1e300], [-1e308, 1e308]], [0.0, 3.0, -1.0], [1e200, -1e300, 1e308],
            [1e308, -1e308, 1e-320], [1e300, 0.5, 1e-300], [1e308, 1e300, 0.5], 1e308)

    def test_no_warning_in_process(self):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            lvca.lvca_filter(*self.HUGE)
            lvca.lvca_filter_diagnostics(*self.HUGE, k_v=1e308)
            reference.diagnose(*_checked(*self.HUGE))
            lvca.haptic_force([1e308], [-1e308], 1e308)
            with pytest.raises(lvca.InputError):
                lvca.lvca_filter(np.array([[1e308, np.longdouble(1e308) * 10]], dtype=np.longdouble),
                                 [0.0], [0.0], [0.0], 0.5, 0.5, 5.0)

    def test_kernel_equals_reference_on_huge_values(self):
        got = lvca.lvca_filter_diagnostics(*self.HUGE)
        ref = reference.diagnose(*_checked(*self.HUGE))
        assert got.situation.tobytes() == ref[0].tobytes()
        assert got.pair_bound.tobytes() == ref[1].tobytes()
        assert got.v_new.tobytes() == ref[3].tobytes() == lvca.lvca_filter(*self.HUGE).tobytes()

    def test_nothing_reaches_stderr(self):
        code = ("import lvca\n"
                f"args = {self.HUGE!r}\n"
                "lvca.lvca_filter(*args); lvca.lvca_filter_diagnostics(*args, k_v=1e308)\n"
                "lvca.haptic_force([1e308], [-1e308], 1e308)\n")
        done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
        assert done.returncode == 0 and done.stderr == "", done.stderr


class TestHaptic:
    def test_eq_14_exactly(self):
        rng = np.random.default_rng(4)
        v_ref, v_new = rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50)
        assert np.array_equal(lvca.haptic_force(v_ref, v_new, 25.0), -25.0 * (v_ref - v_new))

    def test_zero_when_not_cut_and_against_the_cut(self):
        f = lvca.haptic_force(np.array([0.5, 0.5, -0.5]), np.array([0.5, 0.2, -0.1]), 25.0)
        assert f[0] == 0.0 and f[1] == pytest.approx(-7.5) and f[2] == pytest.approx(10.0)

    def test_gain_must_be_finite(self):
        with pytest.raises(ValueError, match="k_v"):
            lvca.haptic_force([0.5], [0.2], math.nan)

    def test_diagnostics_force(self):
        d = lvca.lvca_filter_diagnostics(*two((3.0, 0.0), 0.0, PI, 0.5, 0.0), k_v=25.0)
        assert d.force.tolist() == [-25.0 * (0.5 - 0.4), 0.0]
        assert lvca.lvca_filter_diagnostics(*two((3.0, 0.0), 0.0, PI, 0.5, 0.0)).force is None


class TestDiagnostics:
    def test_consistent_with_the_filter(self):
        rng = np.random.default_rng(8)
        for _ in range(30):
            n = int(rng.integers(2, 12))
            args = (rng.uniform(-3, 3, (n, 2)), rng.uniform(-PI, PI, n), rng.uniform(-0.5, 0.5, n),
                    rng.uniform(-0.6, 0.6, n), rng.uniform(0.2, 0.6, n), 0.5, 5.0)
            d = lvca.lvca_filter_diagnostics(*args)
            assert np.array_equal(d.v_new, lvca.lvca_filter(*args))
            assert np.all(np.diag(d.situation) == Situation.SELF)
            swap = {0: 0, 1: 2, 2: 1, 3: 3, 4: 4, -1: -1}
            assert all(d.situation[j, i] == swap[d.situation[i, j]] for i in range(n) for j in range(n))
            cap = np.minimum(np.abs(args[3]), 0.5)
            assert np.array_equal(d.bound, np.where(args[3] == 0, 0.0, np.minimum(cap, d.pair_bound.min(axis=1))))
            for i in range(n):
                if d.binding[i] >= 0:
                    assert d.pair_bound[i, d.binding[i]] == d.bound[i] < cap[i]
                else:
                    assert d.bound[i] == (cap[i] if args[3][i] else 0.0)

    def test_situation_is_an_int_enum(self):
        assert Situation(3) is Situation.IN_IN and Situation.SELF == -1


def test_lvca_imports_neither_fmpy_nor_orchestrator():
    code = "import sys, lvca; lvca.lvca_filter([[0, 0], [3, 0]], [0, 3], [0.5, 0.5], [0.5, 0.5], 0.5, 0.5, 5)\n" \
           "bad = [m for m in sys.modules if m.split('.')[0] in ('fmpy', 'orchestrator', 'models')]\n" \
           "assert not bad, bad"
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


def test_demo_prints_v_new_and_situations():
    out = subprocess.run([sys.executable, "-m", "lvca"], cwd=ROOT, check=True, capture_output=True, text=True).stdout
    assert "in-in" in out and "out-out" in out and "v_new" in out
    assert out.count("0.5000") >= 4  # at the corners nothing binds
