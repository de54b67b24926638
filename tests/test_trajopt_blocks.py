"""The planner's block-assembled derivatives (afmpc.trajopt.blocks) against CasADi's own, taken on
the whole NLP expanded to one SX graph, at random points."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from afmpc.terrain import Stone, Terrain
from afmpc.trajopt import TrajOptOptions
from afmpc.trajopt.cache import ProblemCache
from afmpc.trajopt.footsteps import select_footsteps


def two_stone_course() -> Terrain:
    """A short course (two stones) so the expanded reference builds in seconds."""
    start = Stone(x=0.6, top=0.0, size_x=1.6, size_y=1.0, shape="flat")
    xs = start.x_max - 0.035 + 0.25 * np.arange(1, 3)
    stones = [
        Stone(x=float(x), top=0.02 * i, size_x=0.07, size_y=0.6, shape="flat") for i, x in enumerate(xs)
    ]
    goal = Stone(x=float(xs[-1]) + 0.25 - 0.035 + 0.6, top=0.0, size_x=1.2, size_y=1.0, shape="flat")
    return Terrain((start, *stones, goal))


@pytest.fixture(scope="module", params=[False, True], ids=["default", "gravity_moment"])
def problem(request):
    options = TrajOptOptions(gravity_moment=request.param)
    cache = ProblemCache()
    layout = select_footsteps(two_stone_course(), options, cache.model.nominal_com_height_m()).layout
    return cache.problem(layout, options)


def _reference(problem):
    """grad f, jac g, triu(hess L) from CasADi's derivatives of the expanded NLP."""
    nlp = problem.nlp
    w, p = ca.SX.sym("w", nlp["x"].shape[0]), ca.SX.sym("p", nlp["p"].shape[0])
    f, g = ca.Function("fg", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()(w, p)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.shape[0])
    H = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), w)[0])
    return ca.Function("ref", [w, p, lam_f, lam_g], [ca.gradient(f, w), ca.jacobian(g, w), H])


def random_points(problem, seed: int, count: int = 3):
    """``count`` random (w, p, lam_f, lam_g) at which to evaluate ``problem``'s derivatives."""
    rng = np.random.default_rng(seed)
    n_w, n_p, n_g = problem.nlp["x"].shape[0], problem.nlp["p"].shape[0], problem.n_constraints
    for _ in range(count):
        w = rng.normal(scale=0.3, size=n_w)
        p = rng.uniform(0.4, 0.6, size=n_p)
        yield w, p, rng.uniform(0.5, 2.0), rng.normal(size=n_g)


def test_block_derivatives_equal_casadis(problem) -> None:
    ref = _reference(problem)
    d = problem.derivatives
    for w, p, lam_f, lam_g in random_points(problem, seed=4):
        grad_ref, J_ref, H_ref = (ca.DM(v).full() for v in ref(w, p, lam_f, lam_g))
        grad = d["grad_f"](w, p)[1].full()
        J = d["jac_g"](w, p)[1].full()
        H = d["hess_lag"](w, p, lam_f, lam_g).full()
        for name, got, want in (("grad_f", grad, grad_ref), ("jac_g", J, J_ref), ("hess_lag", H, H_ref)):
            scale = 1.0 + np.abs(want).max()
            assert np.abs(got - want).max() < 1e-9 * scale, name
    # the sparsity IPOPT is given is the upper triangle
    assert np.allclose(np.tril(H, -1), 0.0)
