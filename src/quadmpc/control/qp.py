"""The QP backend: a small solver protocol and its default implementation on ``daqp``.

Every QP in quadmpc is written in daqp's dense form::

    minimize    ½ zᵀ H z + fᵀ z
    subject to  lower[:n] ≤ z ≤ upper[:n]                (simple bounds, one per variable)
                lower[n:] ≤ A z ≤ upper[n:]               (general rows, ``A`` of shape (k, n))

``H``, ``A`` and the constraint *structure* are fixed at construction (:meth:`QPSolver.setup`);
per step only ``f``, ``upper`` and ``lower`` change (:meth:`QPSolver.solve`). A backend is any
object with these two methods; pass it as ``solver=`` to the MPC classes. Tests inject backends
that fail on purpose (see ``tests/test_mpc_faults.py``).

A backend never decides whether its answer is usable: :class:`QPResult.solved` reports the
solver's own verdict, and the MPC additionally checks finiteness and bounds before using it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["DAQPSolver", "QPResult", "QPSolver", "ScaledQP", "is_solver_instance",
           "make_solver"]

Array = NDArray[np.float64]

# daqp exit flags (see the daqp documentation): > 0 means a solution was found
_DAQP_STATUS = {
    1: "solved",
    2: "solved_soft",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined_initial_set",
    -7: "time_limit",
}


@dataclass(init=False)
class QPResult:
    """What one QP solve returns (a backend's answer).

    Attributes
    ----------
    z : ndarray, shape (n,)
        Primal solution (meaningless unless ``solved``; may contain NaN).
    status : str
        Solver status in words (``"solved"``, ``"infeasible"``, ``"iteration_limit"``, …).
    solved : bool
        The solver's own claim that ``z`` is optimal.
    iterations : int
        Solver iterations.
    qp_time_s : float
        Wall time of the solve [s].

    Notes
    -----
    ``solve_time_s`` is the former name of ``qp_time_s``: reading it, or passing it to the
    constructor, raises an error naming ``qp_time_s``.
    """

    z: Array
    status: str
    solved: bool
    iterations: int
    qp_time_s: float

    def __init__(self, z: Array, status: str, solved: bool, iterations: int = 0,
                 qp_time_s: float = 0.0, **removed: Any) -> None:
        if removed:
            raise TypeError(_removed_keyword("QPResult", removed))
        self.z = z
        self.status = status
        self.solved = solved
        self.iterations = iterations
        self.qp_time_s = qp_time_s

    @property
    def solve_time_s(self) -> float:
        """Removed: raises AttributeError naming :attr:`qp_time_s`."""
        raise AttributeError("QPResult.solve_time_s was renamed qp_time_s (the QP solve's "
                             "wall time [s])")


def _removed_keyword(what: str, given: dict[str, Any]) -> str:
    """The TypeError message for keywords of ``what`` that are not (or no longer) accepted."""
    if "solve_time_s" in given:
        return f"{what}(solve_time_s=...) was renamed {what}(qp_time_s=...)"
    return f"{what}() got unexpected keyword arguments {sorted(given)}"


@runtime_checkable
class QPSolver(Protocol):
    """A QP backend set up once and re-solved with new vectors.

    Methods
    -------
    setup(H, f, A, upper, lower)
        ``H`` (n, n) positive definite, ``f`` (n,), ``A`` (k, n), ``upper``/``lower`` (n + k,)
        in daqp's layout (simple bounds first). Called once.
    solve(f, upper, lower) -> QPResult
        Solve with new vectors of the same shapes; the backend may warm-start from its
        previous solution.

    A backend may also offer ``restart(H, f, A, upper, lower) -> bool``: ``setup`` again
    when ``H`` and ``A`` are the very objects of the last ``setup`` (and, as the caller
    guarantees, unchanged), without reading them; False when it cannot (then ``setup``).
    """

    def setup(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> None:
        """Store the fixed problem data."""
        ...

    def solve(self, f: Array, upper: Array, lower: Array) -> QPResult:
        """Solve for new vectors."""
        ...


RESTART_MARGIN = 10.0
"""A general row ``a`` of ``A`` counts as clearly non-zero for a restart when
``a H⁻¹ aᵀ`` exceeds daqp's ``zero_tol`` by this factor (daqp ignores rows whose
normalized norm falls below ``zero_tol`` and marks them while setting up)."""


class DAQPSolver:
    """Dual active-set backend (``daqp.Model``), set up once, warm-started from its last
    working set on every :meth:`solve`.

    A repeated :meth:`setup` with the same ``H`` and ``A`` (exactly; an MPC's ``reset``)
    keeps the model, its factorization of ``H`` and its normalized rows, and only hands it
    the new vectors with every constraint marked inactive: daqp then forgets its working
    set and solves exactly as a freshly set-up model would (the same iterates, exactly;
    tested). The restart is used where daqp's setup would not mark anything on its own:
    every general row clearly non-zero (see :data:`RESTART_MARGIN`), ``H`` well
    conditioned (``n κ(H) ε < 10⁻³``) and no bound pair closer than ``10⁻⁶``; otherwise a
    new model is built, as on the first setup.

    Parameters
    ----------
    iter_limit : int
        Maximum active-set iterations per solve.
    primal_tol, dual_tol : float
        daqp feasibility tolerances.
    warm_start : bool
        Reuse the previous working set (daqp's default behaviour for ``update``); if False
        the model is re-set-up every solve (slower; for comparisons).
    """

    def __init__(self, iter_limit: int = 1000, primal_tol: float = 1e-9,
                 dual_tol: float = 1e-12, warm_start: bool = True) -> None:
        if int(iter_limit) < 1:
            raise ValueError(f"iter_limit must be >= 1, got {iter_limit!r}")
        self.iter_limit = int(iter_limit)
        self.primal_tol = float(primal_tol)
        self.dual_tol = float(dual_tol)
        self.warm_start = bool(warm_start)
        self._model: object | None = None
        self._data: tuple[Array, Array, Array, Array, Array] | None = None
        self._restart: Any = None   # the inactive sense to restart with; False: never
        self._given: tuple[Array, Array] | None = None  # the H and A objects of the last setup

    def _settings(self) -> dict[str, float]:
        return {"iter_limit": self.iter_limit, "primal_tol": self.primal_tol,
                "dual_tol": self.dual_tol}

    def _new_model(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> object:
        import daqp

        model = daqp.Model()
        model.settings = self._settings()
        flag, _ = model.setup(H, f, A, upper, lower)
        if flag < 0:
            raise ValueError(f"daqp could not set up the QP (exit flag {flag}); "
                             "is H positive definite?")
        return model

    def setup(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> None:
        """Factorize and allocate (see :class:`QPSolver`); again with the same ``H`` and
        ``A``, restart the model instead (see the class notes)."""
        self._given = (H, A)
        H = np.ascontiguousarray(H, dtype=float)
        A = np.ascontiguousarray(A, dtype=float)
        f, upper, lower = np.array(f, float), np.array(upper, float), np.array(lower, float)
        if self._model is not None and self._data is not None and self.warm_start:
            H0, _, A0, _, _ = self._data
            if _same_bits(H, H0) and _same_bits(A, A0) and self._restarted(f, upper, lower):
                self._data = (H0, f, A0, upper, lower)
                return
        self._data = (H.copy(), f, A.copy(), upper, lower)   # copies: compared next time
        self._model = None
        self._restart = None
        self._model = self._new_model(*self._data)

    def restart(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> bool:
        """:meth:`setup` again when ``H`` and ``A`` are the objects the last :meth:`setup`
        was given (which the caller guarantees are unchanged), without comparing them: True
        when the model restarted as a repeated ``setup`` restarts it (see the class notes),
        False otherwise (then call :meth:`setup`)."""
        if (self._model is None or self._data is None or not self.warm_start
                or self._given is None or H is not self._given[0] or A is not self._given[1]):
            return False
        f, upper, lower = np.array(f, float), np.array(upper, float), np.array(lower, float)
        if not self._restarted(f, upper, lower):
            return False
        H0, _, A0, _, _ = self._data
        self._data = (H0, f, A0, upper, lower)
        return True

    def _restarted(self, f: Array, upper: Array, lower: Array) -> bool:
        """Hand the model new vectors with every constraint inactive; False where a restart
        is not known to equal a fresh setup, or daqp refused the vectors."""
        if self._restart is None:
            self._restart = self._restart_sense()
        if self._restart is False or not (upper.shape == lower.shape == self._restart.shape):
            return False
        if np.any(upper - lower < 1e-6):  # bound pairs daqp may treat as equalities
            return False
        model: Any = self._model
        model.settings = self._settings()
        return bool(model.update(f=f, bupper=upper, blower=lower, sense=self._restart) >= 0)

    def _restart_sense(self) -> Any:
        """All-inactive ``sense`` (n + k,) when every general row of ``A`` is clearly non-zero
        in daqp's normalization and ``H`` is well conditioned, else False."""
        assert self._data is not None and self._model is not None
        H, _, A, _, _ = self._data
        n = H.shape[0]
        zero_tol = float(self._model.settings["zero_tol"])  # type: ignore[attr-defined]
        ev = np.linalg.eigvalsh(H)
        if not (ev[0] > 0 and n * (ev[-1] / ev[0]) * np.finfo(float).eps < 1e-3):
            return False
        if A.shape[0]:
            L = np.linalg.cholesky(H)
            Y = np.linalg.solve(L, A.T)
            if not np.all(np.einsum("ij,ij->j", Y, Y) > RESTART_MARGIN * zero_tol):
                return False
        return np.zeros(n + A.shape[0], dtype=np.intc)

    def solve(self, f: Array, upper: Array, lower: Array) -> QPResult:
        """Solve with new vectors (see :class:`QPSolver`)."""
        if self._model is None or self._data is None:
            raise RuntimeError("DAQPSolver.solve called before setup")
        t0 = time.perf_counter()
        model = self._model
        if not self.warm_start:
            H, _, A, _, _ = self._data
            model = self._new_model(H, f, A, upper, lower)
        else:
            flag = int(model.update(f=f, bupper=upper, blower=lower))  # type: ignore[attr-defined]
            if flag < 0:  # refused (a lower bound above its upper one): daqp kept the old data
                status = _DAQP_STATUS.get(flag)
                return QPResult(np.full(self._data[0].shape[0], np.nan),
                                f"daqp_flag_{flag}" if status is None else status, False, 0,
                                time.perf_counter() - t0)
        z, _, flag, info = model.solve()  # type: ignore[attr-defined]
        dt = time.perf_counter() - t0
        flag = int(flag)
        status = _DAQP_STATUS.get(flag)
        return QPResult(z if type(z) is np.ndarray and z.dtype == np.float64
                        else np.asarray(z, float),
                        f"daqp_flag_{flag}" if status is None else status,
                        flag > 0, int(info.get("iterations", 0)), dt)


class ScaledQP:
    """A backend solving the QP in scaled units: ``z = S z̃`` and each general row scaled.

    With the column scale ``S = diag(col_scale)`` and the row scale ``W = diag(row_scale)``
    (all positive), the wrapped backend sees::

        minimize    ½ z̃ᵀ (S H S) z̃ + (S f)ᵀ z̃
        subject to  lower[:n] / S ≤ z̃ ≤ upper[:n] / S,   W lower[n:] ≤ W A S z̃ ≤ W upper[n:]

    the same problem in other units (same feasible set and optimum, ``z = S z̃``), whose
    Hessian and rows are of order one when ``S`` holds the decision variables' typical sizes
    (e.g. input box half-widths) and ``W`` the inverse sizes of the rows (state box
    half-widths). :meth:`solve` takes and returns everything in the original units.

    Parameters
    ----------
    inner : QPSolver
        The backend that solves the scaled QP.
    col_scale : ndarray, shape (n,)
        ``diag(S)``: one scaled unit of each decision variable, in its unit.
    row_scale : ndarray, shape (k,)
        ``diag(W)``: the factor each general row is multiplied by.

    Attributes
    ----------
    bound_scale : ndarray, shape (n + k,)
        ``[1/S; W]``: the factors of ``upper``/``lower`` in daqp's layout.
    """

    def __init__(self, inner: QPSolver, col_scale: Array, row_scale: Array) -> None:
        cs = np.asarray(col_scale, float).reshape(-1)
        rs = np.asarray(row_scale, float).reshape(-1)
        for name, v in (("col_scale", cs), ("row_scale", rs)):
            if not (np.all(np.isfinite(v)) and np.all(v > 0)):
                raise ValueError(f"{name} must be positive finite numbers, got {v!r}")
        self.inner = inner
        self.col_scale, self.row_scale = cs, rs
        self.bound_scale = np.concatenate([1.0 / cs, rs])
        self._hess_scale = np.outer(cs, cs)
        # the H and A objects of the last setup, and their scaled forms
        self._given: tuple[Array, Array, Array, Array] | None = None

    def scaled(self, H: Array, f: Array, A: Array, upper: Array, lower: Array
               ) -> tuple[Array, Array, Array, Array, Array]:
        """The QP data ``(S H S, S f, W A S, upper·[1/S; W], lower·[1/S; W])`` (new arrays)."""
        cs, rs, d = self.col_scale, self.row_scale, self.bound_scale
        return (np.asarray(H, float) * self._hess_scale, np.asarray(f, float) * cs,
                np.asarray(A, float) * rs[:, None] * cs[None, :],
                np.asarray(upper, float) * d, np.asarray(lower, float) * d)

    def setup(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> None:
        """Set the wrapped backend up on the scaled data (see :class:`QPSolver`); the same
        ``H`` and ``A`` give the same scaled ones exactly, so a :class:`DAQPSolver`
        inside restarts."""
        if np.shape(H) != (self.col_scale.size,) * 2 or np.shape(A) != (
                self.row_scale.size, self.col_scale.size):
            raise ValueError(f"ScaledQP set up for {self.col_scale.size} variables and "
                             f"{self.row_scale.size} rows, got H {np.shape(H)}, A "
                             f"{np.shape(A)}")
        Hs, fs, As, us, ls = self.scaled(H, f, A, upper, lower)
        self._given = (H, A, Hs, As)
        self.inner.setup(Hs, fs, As, us, ls)

    def restart(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> bool:
        """The wrapped backend's ``restart`` on the scaled vectors when ``H`` and ``A`` are
        the objects of the last :meth:`setup` (their scaled forms, handed to the backend
        then, are what it restarts with); False when it has none or cannot."""
        inner = getattr(self.inner, "restart", None)
        given = self._given
        if inner is None or given is None or H is not given[0] or A is not given[1]:
            return False
        d = self.bound_scale
        return bool(inner(given[2], np.asarray(f, float) * self.col_scale, given[3],
                          np.asarray(upper, float) * d, np.asarray(lower, float) * d))

    def solve(self, f: Array, upper: Array, lower: Array) -> QPResult:
        """Solve for new vectors in the original units; ``z`` is returned unscaled."""
        d = self.bound_scale
        res = self.inner.solve(f * self.col_scale, upper * d, lower * d)
        z = res.z
        if type(z) is np.ndarray and z.shape == self.col_scale.shape:
            z = z * self.col_scale
        return QPResult(z, res.status, res.solved, res.iterations, res.qp_time_s)


def _same_bits(a: Array, b: Array) -> bool:
    """``a`` and ``b`` (contiguous float arrays) hold the same numbers exactly."""
    return a.shape == b.shape and bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


def is_solver_instance(solver: object | None) -> bool:
    """True when ``solver`` is a ready :class:`QPSolver` object (not a name or a factory)."""
    return (solver is not None and not isinstance(solver, (str, type, dict))
            and hasattr(solver, "setup") and hasattr(solver, "solve"))


def make_solver(solver: object | None) -> QPSolver:
    """A fresh backend from ``solver``.

    Parameters
    ----------
    solver : None, "daqp", a QPSolver instance, or a zero-argument callable returning one

    Returns
    -------
    QPSolver
    """
    if solver is None or (isinstance(solver, str) and solver == "daqp"):
        return DAQPSolver()
    if isinstance(solver, str):
        raise ValueError(f"solver must be 'daqp', a QPSolver or a factory, got {solver!r}")
    if is_solver_instance(solver):
        return solver  # type: ignore[return-value]  # a QPSolver instance
    if callable(solver):
        made = solver()
        if not (hasattr(made, "setup") and hasattr(made, "solve")):
            raise ValueError("the solver factory must return an object with setup() and solve()")
        return made
    raise ValueError(f"solver must be 'daqp', a QPSolver or a factory, got {type(solver).__name__}")
