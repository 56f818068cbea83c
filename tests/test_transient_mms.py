"""Temporal order of the transient on a manufactured time-dependent solution derived in
sympy from the paper's equations (tests/mms_transient.py), independent of the package's
residual; docs/numerics.md section 14 says why the order is read from the differences of
the runs and how the exact solution enters."""

import numpy as np
import pytest

from fvsolver.solvers.full import FullProblem
from fvsolver.solvers.full.stepping import pseudo_time
from fvsolver.solvers.full.transient import TransientSettings, integrate

NY, NS, T = 16, 8, 0.5
FIELDS = ("u", "v", "w", "p", "s")


@pytest.fixture(scope="module")
def mms():
    from .mms_transient import transient_manufactured

    m = transient_manufactured()
    prob = FullProblem(m.channel, m.rheology, m.theta, m.eps, m.froude, 1.0, NS, NY, m.delta,
                       control="area", area=1.0)

    def exact(t):
        e = m.exact_state(NS, NY, t)
        return prob.pack(*(e[k] for k in (*FIELDS, "yl", "yr")))

    # t = 0 is tests/mms_full.py's steady solution: its discrete steady state (flux control
    # at the exact flux, as tests/test_full.py solves it) is an exactly consistent start
    steady = FullProblem(m.channel, m.rheology, m.theta, m.eps, m.froude, 1.0, NS, NY,
                         m.delta, flux_target=m.steady.flux(), sources=m.sources(NS, NY, 0.0))
    xs = pseudo_time(steady, exact(0.0), tol=1e-11, max_iter=40).x
    prob.area = prob.area_of(xs)
    return m, prob, exact, xs


def _run(m, prob, xs, k, t_end=T, forcing=None):
    forcing = forcing or (lambda t: m.sources(NS, NY, t))
    # tol = 0: never "steady" (the start is a steady state of the t = 0 sources to round-off)
    r = integrate(prob, xs, TransientSettings(fixed_dt=t_end / k, t_end=t_end, tol=0.0,
                                              rtol=1e-8), forcing=forcing)
    assert r.t == pytest.approx(t_end, rel=1e-12) and r.steps == k
    return r.x


def _orders(prob, runs):
    """log2 of the ratio of successive max-norm differences, field by field."""
    d = [prob.unpack(runs[i] - runs[i + 1]) for i in range(len(runs) - 1)]
    return {f: [float(np.log2(np.max(np.abs(d[i][f])) / np.max(np.abs(d[i + 1][f]))))
                for i in range(len(d) - 1)] for f in FIELDS}


def test_the_manufactured_solution_is_what_it_claims(mms):
    m, prob, exact, xs = mms
    y = np.linspace(m.y_left, m.y_right, 11)
    for t in (0.0, 0.3, 0.7):
        assert np.max(np.abs(m.kinematic_defect(y, t))) < 1e-13  # w - eps v s_y = s_t
        assert m.area(t) == pytest.approx(m.area(0.0), rel=1e-13)  # the area is conserved
    a, b = m.s(y, 0.7), m.s(y, 0.0)
    assert np.max(np.abs(a - b)) > 0.02  # the surface moves (by up to 0.027 at t = 0.7)


def test_bdf2_is_second_order_in_time_on_the_manufactured_solution(mms):
    """Fixed dt = T/16, T/32, T/64 on 16 x 8: the spatial error (4.9e-2 in u) is the same
    vector in every run, so the differences of the runs are the temporal error; u, p and s
    show order >= 1.9 (measured 2.03, 2.08, 2.11). v and w, which carry a'(t) and so twice the
    frequency, are still pre-asymptotic at these steps (1.52, 1.48; the slow test below shows
    them at 1.91 on T/64 ... T/256). Against the exact solution: the change of the state over
    [0, T] is that of the exact solution to the spatial error (measured 7 % in u, 4 % in s;
    dropping Fr^2 u_t from the sources makes it 101 % in u)."""
    m, prob, exact, xs = mms
    runs = [_run(m, prob, xs, k) for k in (16, 32, 64)]
    orders = _orders(prob, runs)
    for f in ("u", "p", "s"):
        assert orders[f][0] >= 1.9, (f, orders)
    for f in ("v", "w"):
        assert orders[f][0] >= 1.4, (f, orders)
    change = prob.unpack(exact(T) - exact(0.0))
    err = prob.unpack((runs[-1] - xs) - (exact(T) - exact(0.0)))
    for f in ("u", "s"):
        assert np.max(np.abs(err[f])) < 0.2 * np.max(np.abs(change[f])), f


@pytest.mark.slow
def test_every_field_is_second_order_in_time_at_smaller_steps(mms):
    m, prob, exact, xs = mms
    runs = [_run(m, prob, xs, k) for k in (64, 128, 256)]
    orders = _orders(prob, runs)
    for f in FIELDS:
        assert orders[f][0] >= 1.85, (f, orders)


def test_the_transient_manufactured_cache_is_current():
    """tests/data/mms_transient_generated.json is generated from tests/mms_transient.py and
    tests/mms_full.py; if this fails, run `PYTHONPATH=. python tests/data/make_mms_full.py`."""
    import json

    from .mms_transient import CACHE, fingerprint

    assert json.loads(CACHE.read_text())["fingerprint"] == fingerprint()
