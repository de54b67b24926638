"""An NLP as a sum of small blocks, with its derivatives assembled block by block.

The trajectory optimization's nonlinear terms are a few small functions (a knot's kinematics and
cost, an interval's dynamics and contact rows, a touchdown's foothold policy) applied at every knot,
interval or step, plus linear constraints. Inlined into one SX graph, the NLP's Lagrangian Hessian
is what makes a cold ``afmpc plan`` slow: CasADi colours and differentiates the whole graph (1.1 of
the 1.9 s of building on a 6-stone course, the Jacobian 0.4 s). Built as an MX graph of mapped
calls it builds in a quarter of the time, but IPOPT then evaluates MX derivatives by colouring too
(Hessian 24 ms per evaluation against 3.8 ms).

Here every block's derivatives are taken once, symbolically, on the block alone (an SX function of
a few dozen variables), mapped over the block's calls, and the calls' entries are summed into the
NLP's sparse Jacobian, Lagrangian Hessian (upper triangle) and gradient by one constant sparse
matrix each. IPOPT gets them as its ``jac_g``, ``hess_lag`` and ``grad_f``: exactly the
derivatives CasADi would generate (tests/test_trajopt_blocks.py compares them), without the
whole-graph colouring.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from afmpc.trajopt.compiled import CompileReport, Derivative, cached_derivatives


@dataclass(frozen=True)
class Block:
    """One nonlinear term applied at several places of the decision vector w.

    Attributes:
        fn: SX function (z (n_z), params (n_p)) -> (g (m), cost (1)).
        z_index: (n_z, calls) indices into w of each call's z.
        params: (n_p, calls) each call's parameters (an expression of the NLP's parameters).
        g_row: first row of the block's constraints in g; call c's rows follow at g_row + m c.
    """

    fn: ca.Function
    z_index: np.ndarray
    params: ca.MX
    g_row: int

    @property
    def calls(self) -> int:
        return self.z_index.shape[1]

    @property
    def m(self) -> int:
        return self.fn.size1_out(0)


def _nonzero_function(name: str, inputs: list, expr: ca.SX) -> tuple[ca.Function, np.ndarray, np.ndarray]:
    """SX function of ``inputs`` returning the structural nonzeros of ``expr`` (as a column), and
    their (row, column) positions in ``expr``."""
    rows, cols = expr.sparsity().get_triplet()
    return ca.Function(name, inputs, [expr.nz[:]]), np.asarray(rows, int), np.asarray(cols, int)


def block_derivatives(fn: ca.Function) -> list[Derivative]:
    """A block's Jacobian, Lagrangian Hessian (sigma cost + lam^T g) and cost gradient with
    respect to its z, each as an SX function of its structural nonzeros with their (row, column)
    in the block (an all-zero derivative is left out)."""
    z, pp = ca.SX.sym("z", fn.size1_in(0)), ca.SX.sym("p", fn.size1_in(1))
    lam, sig = ca.SX.sym("lam", fn.size1_out(0)), ca.SX.sym("sigma")
    g_b, c_b = fn(z, pp)
    H, _ = ca.hessian(sig * c_b + ca.dot(lam, g_b), z)
    out = []
    for kind, inputs, expr in (
        ("jac", [z, pp], ca.jacobian(g_b, z)),
        ("hess", [z, pp, sig, lam], H),
        ("grad", [z, pp], ca.gradient(c_b, z)),
    ):
        f, r, c = _nonzero_function(f"{fn.name()}_{kind}", inputs, expr)
        if r.size:
            out.append((kind, f, r, c))
    return out


class BlockDerivatives:
    """The NLP's derivative functions (:meth:`functions`) from its blocks and linear rows."""

    def __init__(self, n_w: int, w: ca.MX, p: ca.MX) -> None:
        self.n_w, self.w, self.p = n_w, w, p
        self.blocks: list[Block] = []
        self._linear: list[tuple[int, ca.DM]] = []  # (first row, constant Jacobian rows)

    def add(self, block: Block) -> ca.MX:
        """Register a block; returns its constraints (m calls, column-major) and costs (1, calls)."""
        self.blocks.append(block)
        g, cost = block.fn.map(block.calls)(self._z(block), block.params)
        return ca.vec(g), cost

    def add_linear(self, g_row: int, A: ca.DM) -> ca.MX:
        """Register linear rows A w (A: constant (rows, n_w)); returns A w."""
        self._linear.append((g_row, A))
        return ca.mtimes(A, self.w)

    def _z(self, block: Block) -> ca.MX:
        idx = block.z_index
        return ca.reshape(self.w[idx.ravel(order="F").tolist()], idx.shape[0], idx.shape[1])

    def functions(
        self, f: ca.MX, g: ca.MX, compiled: bool = False, report: CompileReport | None = None
    ) -> dict[str, ca.Function]:
        """IPOPT's ``grad_f``, ``jac_g`` and ``hess_lag`` for the NLP (f, g) built from the blocks;
        ``compiled``: each block's derivative functions compiled to C and kept on disk
        (:func:`afmpc.trajopt.compiled.cached_derivatives`, which fills in ``report``)."""
        n_g = g.shape[0]
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
        fns = [b.fn for b in self.blocks]
        if compiled:
            derived = cached_derivatives(fns, block_derivatives, report)
        else:
            derived = [block_derivatives(fn) for fn in fns]
        parts = [(b, *d) for b, ds in zip(self.blocks, derived, strict=True) for d in ds]
        jac_rows, jac_cols, jac_vals = [], [], []
        hess_rows, hess_cols, hess_vals, hess_keep = [], [], [], []
        grad_idx, grad_vals = [], []
        for b, kind, fn, r, c in parts:
            z_mx, mapped = self._z(b), fn.map(b.calls)
            if kind == "jac":  # block rows i of call k are g rows g_row + m k + i; columns z's
                jac_vals.append(ca.vec(mapped(z_mx, b.params)))
                calls = np.arange(b.calls)
                jac_rows.append((b.g_row + b.m * calls[None, :] + r[:, None]).ravel(order="F"))
                jac_cols.append(b.z_index[c, :].ravel(order="F"))
            elif kind == "hess":
                lam_b = ca.reshape(lam_g[b.g_row : b.g_row + b.m * b.calls], b.m, b.calls)
                hess_vals.append(ca.vec(mapped(z_mx, b.params, lam_f, lam_b)))
                gr, gc = b.z_index[r, :].ravel(order="F"), b.z_index[c, :].ravel(order="F")
                hess_rows.append(np.minimum(gr, gc))
                hess_cols.append(np.maximum(gr, gc))
                # H_w[i, j] sums the block's H[a, b] with z_a = w_i, z_b = w_j: the upper triangle
                # takes the entries with i <= j (their mirror images are the lower triangle's)
                hess_keep.append(gr <= gc)
            else:
                grad_vals.append(ca.vec(mapped(z_mx, b.params)))
                grad_idx.append(b.z_index[r, :].ravel(order="F"))
        for row, A in self._linear:
            r, c = A.sparsity().get_triplet()
            jac_rows.append(row + np.asarray(r, int))
            jac_cols.append(np.asarray(c, int))
            jac_vals.append(ca.MX(ca.DM(A.nonzeros())))
        J = _assemble(n_g, self.n_w, jac_rows, jac_cols, jac_vals)
        H = _assemble(self.n_w, self.n_w, hess_rows, hess_cols, hess_vals, hess_keep)
        grad = _assemble(self.n_w, 1, grad_idx, [np.zeros_like(i) for i in grad_idx], grad_vals)
        w, p = self.w, self.p
        return {
            "grad_f": ca.Function("grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("jac_g", [w, p], [g, J], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function(
                "hess_lag", [w, p, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]
            ),
        }


def _assemble(
    n_rows: int,
    n_cols: int,
    rows: list[np.ndarray],
    cols: list[np.ndarray],
    values: list[ca.MX],
    keep: list[np.ndarray] | None = None,
) -> ca.MX:
    """The sparse (n_rows, n_cols) matrix with the entries ``values`` at (rows, cols), entries at
    the same place summed and entries not in ``keep`` dropped, as one constant sparse product."""
    r, c = np.concatenate(rows), np.concatenate(cols)
    v = ca.vertcat(*values)
    kept = np.flatnonzero(np.concatenate(keep)) if keep is not None else np.arange(r.size)
    sp, mapping = ca.Sparsity.triplet(n_rows, n_cols, r[kept].tolist(), c[kept].tolist(), True)
    S = ca.DM(ca.Sparsity.triplet(sp.nnz(), r.size, list(mapping), kept.tolist()), 1.0)
    return ca.MX(sp, ca.mtimes(S, v))
