"""PAFARTNA: Fuzzy ART with complement coding and fast learning, plus the CD operations.

Sections II–IV of Araújo (IEEE TNN 2006). A category j is stored as its complement-coded weight
vector w_j = (u_j, v_j^c), so its FAR R_j is the box [u_j, v_j] and |R_j| = M − |w_j|.

Two search paths give the same answer bit for bit:

* ``index=False``: the paper's search over every committed category, in numpy (the reference);
* ``index=True`` (default): the same arithmetic in numba over a candidate grid. With complement
  coding and beta = 1 a category can pass vigilance (2) only if R_j ⊕ x keeps
  |R_j ⊕ x| <= (1 − rho)·M = D (eq. (5)), so its lower corner u_j lies within D of x on every
  axis. Lower corners are filed in a uniform grid of cell side >= D over the first two axes, and
  only the 3 x 3 cells around x are searched.

Both evaluate |I ∧ w_j| and |w_j| as left-to-right sums and |I| as M (complement coding makes
|I| = M exactly in the paper), so the candidate set changes nothing but the cost.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["PAFARTNA"]

_GRID_MAX_CELLS_PER_AXIS = 1024
# Cells are a hair wider than D so that float rounding in u*G and x*G can never push a category
# that might pass vigilance out of the 3 x 3 neighbourhood.
_CELL_SLACK = 1.0 + 1e-6


# --------------------------------------------------------------------------------------------
# numba kernels: they mutate the arrays they are given and never allocate per point.


@njit(cache=True)
def _cell_of(w, j, dim, gx, gy):
    cx = min(int(w[j, 0] * gx), gx - 1)
    cy = min(int(w[j, 1] * gy), gy - 1) if dim > 1 else 0
    return cx * gy + cy


@njit(cache=True)
def _link(j, cell, head, nxt, prv, cell_of):
    cell_of[j] = cell
    prv[j] = -1
    nxt[j] = head[cell]
    if head[cell] != -1:
        prv[head[cell]] = j
    head[cell] = j


@njit(cache=True)
def _unlink(j, head, nxt, prv, cell_of):
    cell = cell_of[j]
    if prv[j] != -1:
        nxt[prv[j]] = nxt[j]
    else:
        head[cell] = nxt[j]
    if nxt[j] != -1:
        prv[nxt[j]] = prv[j]
    cell_of[j] = -1


@njit(cache=True)
def _refile(j, w, dim, gx, gy, head, nxt, prv, cell_of):
    cell = _cell_of(w, j, dim, gx, gy)
    if cell != cell_of[j]:
        if cell_of[j] != -1:
            _unlink(j, head, nxt, prv, cell_of)
        _link(j, cell, head, nxt, prv, cell_of)


@njit(cache=True)
def _rebuild_index(w, n, dim, gx, gy, head, nxt, prv, cell_of):
    head[:] = -1
    cell_of[:] = -1
    for j in range(n - 1, -1, -1):
        _link(j, _cell_of(w, j, dim, gx, gy), head, nxt, prv, cell_of)


@njit(cache=True)
def _learn_block(x, w, wnorm, n, rho, alpha, gx, gy, head, nxt, prv, cell_of, labels, start):
    """Learn rows x[start:] until done or capacity is full; return (rows done, new n)."""
    m = x.shape[1]
    m2 = 2 * m
    cap = w.shape[0]
    threshold = rho * m
    inp = np.empty(m2)
    i = start
    while i < x.shape[0]:
        for k in range(m):
            inp[k] = x[i, k]
            inp[m + k] = 1.0 - x[i, k]
        cx = min(int(x[i, 0] * gx), gx - 1)
        cy = min(int(x[i, 1] * gy), gy - 1) if m > 1 else 0
        best = -1
        best_t = -1.0
        for ax in range(max(cx - 1, 0), min(cx + 2, gx)):
            for ay in range(max(cy - 1, 0), min(cy + 2, gy)):
                j = head[ax * gy + ay]
                while j != -1:
                    s = 0.0
                    for k in range(m2):
                        s += min(inp[k], w[j, k])
                    if s >= threshold:
                        t = s / (alpha + wnorm[j])
                        if t > best_t or (t == best_t and j < best):
                            best_t = t
                            best = j
                    j = nxt[j]
        if best == -1:
            if n == cap:
                break
            best = n
            s = 0.0
            for k in range(m2):
                w[best, k] = inp[k]
                s += inp[k]
            wnorm[best] = s
            n += 1
            _link(best, _cell_of(w, best, m, gx, gy), head, nxt, prv, cell_of)
        else:
            s = 0.0
            for k in range(m2):
                v = min(inp[k], w[best, k])
                w[best, k] = v
                s += v
            wnorm[best] = s
            _refile(best, w, m, gx, gy, head, nxt, prv, cell_of)
        labels[i] = best
        i += 1
    return i, n


# --------------------------------------------------------------------------------------------
# The numpy reference: the paper's full search, written for clarity.


def _sum_columns(a: np.ndarray) -> np.ndarray:
    """Row sums accumulated left to right, the same order the numba kernel uses."""
    total = np.zeros(a.shape[0])
    for k in range(a.shape[1]):
        total = total + a[:, k]
    return total


def _complement_code(x: np.ndarray) -> np.ndarray:
    """I = (x, x^c) with x^c = 1 − x (Section II)."""
    return np.concatenate([x, 1.0 - x])


def _box_weights(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """w = (u, v^c) for the box [u, v] (Section III-B)."""
    return np.concatenate([lower, 1.0 - upper])


class PAFARTNA:
    """Prune-able Fuzzy ART with complement coding and fast learning (beta = 1).

    Categories are numbered 0..N−1 (the paper's 1..N). ``learn``/``learn_many`` are the FARTNA
    operations; ``prune``, ``direct_update`` and ``direct_create`` are the CD operations CP, CDU
    and CDC of Section III.
    """

    def __init__(
        self,
        dim: int = 2,
        rho: float = 0.9,
        alpha: float = 0.001,
        *,
        index: bool = True,
        capacity: int = 1024,
    ) -> None:
        if not isinstance(dim, int | np.integer) or dim < 1:
            raise ValueError(f"dim must be an integer >= 1 (the input dimension M), got {dim!r}")
        if not (isinstance(rho, float | int | np.floating) and 0.0 <= rho <= 1.0):
            raise ValueError(f"rho must lie in [0, 1] (the vigilance of eq. (2)), got {rho!r}")
        if not (isinstance(alpha, float | int | np.floating) and alpha > 0.0):
            raise ValueError(f"alpha must be > 0 (the choice parameter of T_j), got {alpha!r}")
        self.dim = int(dim)
        self.rho = float(rho)
        self.alpha = float(alpha)
        self.index = bool(index)
        capacity = max(int(capacity), 16)
        self._w = np.ones((capacity, 2 * self.dim))
        self._wnorm = np.zeros(capacity)
        self._n = 0
        reach = (1.0 - self.rho) * self.dim * _CELL_SLACK
        cells = _GRID_MAX_CELLS_PER_AXIS if reach <= 0 else int(1.0 / reach)
        cells = min(max(cells, 1), _GRID_MAX_CELLS_PER_AXIS)
        self._gx = cells
        self._gy = cells if self.dim > 1 else 1
        self._head = np.full(self._gx * self._gy, -1, dtype=np.int64)
        self._nxt = np.full(capacity, -1, dtype=np.int64)
        self._prv = np.full(capacity, -1, dtype=np.int64)
        self._cell = np.full(capacity, -1, dtype=np.int64)

    # ---- state ------------------------------------------------------------------------------

    @property
    def n_categories(self) -> int:
        """N, the number of committed categories."""
        return self._n

    @property
    def max_size(self) -> float:
        """(1 − rho)·M, the bound (5) on |R_j|."""
        return (1.0 - self.rho) * self.dim

    @property
    def weights(self) -> np.ndarray:
        """Read-only (N, 2M) view of the complement-coded weights w_j = (u_j, v_j^c)."""
        view = self._w[: self._n]
        view = view.view()
        view.flags.writeable = False
        return view

    def rectangles(self) -> np.ndarray:
        """(N, 2, M) array: [:, 0] the lower corners u_j, [:, 1] the upper corners v_j.

        v_j = 1 − v_j^c is rounded, so it is clamped to >= u_j: a box is never inverted by a
        last-bit error (u = 1e-300 gives 1 − (1 − u) = 0).
        """
        w = self._w[: self._n]
        lower = w[:, : self.dim]
        return np.stack([lower, np.maximum(1.0 - w[:, self.dim :], lower)], axis=1)

    # ---- read-only queries ------------------------------------------------------------------

    def choice(self, x: np.ndarray) -> np.ndarray:
        """T_j(I) = |I ∧ w_j| / (alpha + |w_j|) for every category (eq. (1))."""
        inp = _complement_code(self._check_point(x))
        return _sum_columns(np.minimum(inp, self._w[: self._n])) / (
            self.alpha + self._wnorm[: self._n]
        )

    def match(self, x: np.ndarray) -> np.ndarray:
        """C_j(I) = |I ∧ w_j| / |I| for every category (vigilance (2) compares it with rho)."""
        inp = _complement_code(self._check_point(x))
        return _sum_columns(np.minimum(inp, self._w[: self._n])) / self.dim

    def winner(self, x: np.ndarray) -> int:
        """The category ``learn(x)`` would resonate with, or −1 if it would commit a new one."""
        return self._full_search(_complement_code(self._check_point(x)))

    # ---- FARTNA operations ------------------------------------------------------------------

    def learn(self, x: np.ndarray) -> int:
        """Present one input x in [0, 1]^M; return the category it became associated with."""
        return int(self.learn_many(self._check_point(x)[None, :])[0])

    def learn_many(self, inputs: np.ndarray, *, check: bool = True) -> np.ndarray:
        """Present the rows of ``inputs`` in order; result for result the same as ``learn``.

        ``check=False`` skips the input validation for callers whose points are already a
        C-contiguous float64 (n, M) array inside [0, 1]^M (the map learner's are).
        """
        x = self._check_points(inputs) if check else inputs
        labels = np.empty(x.shape[0], dtype=np.int64)
        if self.index:
            done = 0
            while done < x.shape[0]:
                done, self._n = _learn_block(
                    x, self._w, self._wnorm, self._n, self.rho, self.alpha, self._gx, self._gy,
                    self._head, self._nxt, self._prv, self._cell, labels, done,
                )
                if done < x.shape[0]:
                    self._grow()
        else:
            for i in range(x.shape[0]):
                labels[i] = self._learn_reference(x[i])
        return labels

    def _full_search(self, inp: np.ndarray) -> int:
        n = self._n
        if n == 0:
            return -1
        activity = _sum_columns(np.minimum(inp, self._w[:n]))
        passes = activity >= self.rho * self.dim
        if not passes.any():
            return -1
        choice = np.where(passes, activity / (self.alpha + self._wnorm[:n]), -1.0)
        return int(np.argmax(choice))

    def _learn_reference(self, x: np.ndarray) -> int:
        """Eqs. (1)–(3): search in order of T, mismatch reset, commit or fast learning."""
        inp = _complement_code(x)
        j = self._full_search(inp)
        if j == -1:
            j = self._append(inp)
        else:
            self._set(j, np.minimum(inp, self._w[j]))
        return j

    # ---- CD operations (Section III) --------------------------------------------------------

    def prune(self, j: int, preserve_order: bool = False) -> None:
        """CP: remove category j.

        Default, eqs. (6)–(7): the last category moves into slot j (it is renumbered to j).
        ``preserve_order=True``, eq. (8): categories j+1..N−1 shift down by one, so every later
        search gives the answer a network that never had category j would give.
        """
        j = self._check_index(j)
        last = self._n - 1
        if preserve_order:
            self._w[j:last] = self._w[j + 1 : last + 1]
            self._wnorm[j:last] = self._wnorm[j + 1 : last + 1]
            self._w[last] = 1.0
            self._wnorm[last] = 0.0
            self._n = last
            _rebuild_index(
                self._w, self._n, self.dim, self._gx, self._gy,
                self._head, self._nxt, self._prv, self._cell,
            )
            return
        _unlink(j, self._head, self._nxt, self._prv, self._cell)
        if j != last:
            _unlink(last, self._head, self._nxt, self._prv, self._cell)
            self._w[j] = self._w[last]
            self._wnorm[j] = self._wnorm[last]
            _refile(j, self._w, self.dim, self._gx, self._gy,
                    self._head, self._nxt, self._prv, self._cell)
        self._w[last] = 1.0
        self._wnorm[last] = 0.0
        self._n = last

    def direct_update(self, j: int, lower: np.ndarray, upper: np.ndarray) -> None:
        """CDU: set R_j to the box [lower, upper] (shrink, grow or displace).

        Refused with ``ValueError`` when the new weights would break (4) or the size bound (5).
        """
        j = self._check_index(j)
        self._set(j, self._checked_box(lower, upper))

    def direct_create(self, lower: np.ndarray, upper: np.ndarray) -> int:
        """CDC: commit a new category whose FAR is exactly [lower, upper]; return its index.

        The paper commits w = 0 and then shrinks it by a CDU; the result is the same box.
        """
        return self._append(self._checked_box(lower, upper))

    # ---- internals --------------------------------------------------------------------------

    def _append(self, weights: np.ndarray) -> int:
        if self._n == self._w.shape[0]:
            self._grow()
        j = self._n
        self._n += 1
        self._w[j] = weights
        self._wnorm[j] = _sum_columns(weights[None, :])[0]
        _link(j, _cell_of(self._w, j, self.dim, self._gx, self._gy),
              self._head, self._nxt, self._prv, self._cell)
        return j

    def _set(self, j: int, weights: np.ndarray) -> None:
        self._w[j] = weights
        self._wnorm[j] = _sum_columns(weights[None, :])[0]
        _refile(j, self._w, self.dim, self._gx, self._gy,
                self._head, self._nxt, self._prv, self._cell)

    def _grow(self) -> None:
        cap = self._w.shape[0]
        extra = cap
        self._w = np.concatenate([self._w, np.ones((extra, 2 * self.dim))])
        self._wnorm = np.concatenate([self._wnorm, np.zeros(extra)])
        self._nxt = np.concatenate([self._nxt, np.full(extra, -1, dtype=np.int64)])
        self._prv = np.concatenate([self._prv, np.full(extra, -1, dtype=np.int64)])
        self._cell = np.concatenate([self._cell, np.full(extra, -1, dtype=np.int64)])

    def _checked_box(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        lo = self._as_vector(lower, "lower")
        hi = self._as_vector(upper, "upper")
        if np.any(lo > hi):
            raise ValueError(f"lower corner {lo.tolist()} exceeds upper corner {hi.tolist()}")
        weights = _box_weights(lo, hi)
        if np.any(weights < 0.0) or np.any(weights > 1.0):
            raise ValueError(
                f"box [{lo.tolist()}, {hi.tolist()}] leaves [0, 1]^M: its weights break (4)"
            )
        norm = _sum_columns(weights[None, :])[0]
        if norm < self.rho * self.dim:
            raise ValueError(
                f"box size {self.dim - norm:.6g} exceeds (1 - rho)·M = {self.max_size:.6g}: "
                "it breaks the size bound (5)"
            )
        return weights

    def _as_vector(self, value: np.ndarray, name: str) -> np.ndarray:
        vec = np.asarray(value, dtype=np.float64)
        if vec.shape != (self.dim,):
            raise ValueError(f"{name} must have shape ({self.dim},), got {vec.shape}")
        if not np.all(np.isfinite(vec)):
            raise ValueError(f"{name} must be finite, got {vec.tolist()}")
        return vec

    def _check_point(self, x: np.ndarray) -> np.ndarray:
        return self._check_points(np.asarray(x, dtype=np.float64)[None, ...])[0]

    def _check_points(self, inputs: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(inputs, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(f"inputs must have shape (n, {self.dim}), got {x.shape}")
        if not np.all((x >= 0.0) & (x <= 1.0)):
            bad = np.argwhere(~((x >= 0.0) & (x <= 1.0)))[0][0]
            raise ValueError(f"input row {bad} = {x[bad].tolist()} is not in [0, 1]^{self.dim}")
        return x

    def _check_index(self, j: int) -> int:
        if not isinstance(j, int | np.integer) or not 0 <= j < self._n:
            raise ValueError(f"category index must be in 0..{self._n - 1}, got {j!r}")
        return int(j)

    def __repr__(self) -> str:
        return (
            f"PAFARTNA(dim={self.dim}, rho={self.rho}, alpha={self.alpha}, "
            f"n_categories={self._n}, index={self.index})"
        )
