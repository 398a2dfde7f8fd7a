"""PAFARTNA: Fuzzy ART with complement coding and fast learning, plus the CD operations.

Sections II–IV of Araújo (IEEE TNN 2006). A category j is stored as its complement-coded weight
vector w_j = (u_j, v_j^c), so its FAR R_j is the box [u_j, v_j] and |R_j| = M − |w_j|.

Two search paths give the same answer bit for bit:

* ``index=False``: the paper's search over every committed category, in numpy (the reference);
* ``index=True`` (default): the same arithmetic in numba over a candidate grid. With complement
  coding and beta = 1, x passes vigilance (2) for category j only if |R_j ⊕ x| <= (1 − rho)·M
  = D (eq. (5)), i.e. only if the L1 distance from x to R_j is at most its *reach*
  r_j = D − |R_j| = |w_j| − rho·M. So x can only resonate with a category whose reach box
  [u_j − r_j, v_j + r_j] contains it. Each category is filed in every cell (a uniform grid
  over the first two axes) that its reach box overlaps, and a point searches its own cell
  only. Learning grows R_j by exactly what it takes from r_j, so the reach box only shrinks
  (a category leaves cells, never enters new ones, while it learns); a CD operation refiles.

Both evaluate |I ∧ w_j| and |w_j| as left-to-right sums and |I| as M (complement coding makes
|I| = M exactly in the paper), so the candidate set changes nothing but the cost.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["PAFARTNA"]

_GRID_MAX_CELLS_PER_AXIS = 1024
# A cell's side is D, or up to 2D where a grid of side D would not fit this many cells (in
# cache: 12 bytes each). A point examines the categories whose reach box overlaps its cell, so
# smaller cells examine fewer (bench/bench_fart.py, cand/pt) but file each category in more
# of them, and a grid that misses the cache costs a miss per point: at rho 0.999 (D = 0.002,
# 500² cells of side D) cells of 2D learnt 1.3× faster on both wall streams, at 0.99 (50²)
# they were no faster.
_GRID_CACHED_CELLS = 64 * 1024
# Added to every reach: float rounding in |I ∧ w_j| (~1e-16) can never let a point pass
# vigilance outside a reach box this much wider.
_REACH_SLACK = 1e-9
# Slots a cell's bucket starts with when it is first written; a full bucket moves to the end of
# the pool with twice as many.
_BUCKET_MIN = 4
_NO_MARKS = np.zeros(0, dtype=np.bool_)


def _grid_cells(max_size: float, axes: int) -> int:
    """Cells per axis of the candidate grid: of side D = ``max_size``, widened up to 2D so
    that the grid holds at most _GRID_CACHED_CELLS cells, and at most
    _GRID_MAX_CELLS_PER_AXIS of them."""
    if max_size * _GRID_MAX_CELLS_PER_AXIS <= 1.0:
        return _GRID_MAX_CELLS_PER_AXIS
    at_d = 1.0 / max_size
    widen = min(max((at_d**axes / _GRID_CACHED_CELLS) ** (1.0 / axes), 1.0), 2.0)
    return min(max(int(at_d / widen), 1), _GRID_MAX_CELLS_PER_AXIS)


# --------------------------------------------------------------------------------------------
# numba kernels: they mutate the arrays they are given and never allocate per point.
#
# The index: ``bucket[c] = (start, count, capacity)`` places the numbers of cell c's candidates
# in slots start.. of ``pool``; ``span[j] = (x0, x1, y0, y1)`` are the cells (inclusive) j is
# filed in, x0 = −1 when it is not filed; ``meta = (pool slots used, largest bucket capacity,
# candidates examined)``. The small helpers
# are inlined: a call between kernels passes every array with reference counting, which cost
# more than the search.

_START, _COUNT, _CAP = 0, 1, 2


@njit(cache=True, inline="always")
def _min(a, b):
    """np.minimum's choice for non-NaN floats: the second on a tie (−0.0 vs 0.0)."""
    return a if a < b else b


@njit(cache=True, inline="always")
def _axis_cells(lo, hi, g):
    a = min(max(math.floor(lo * g), 0), g - 1)
    b = min(max(math.floor(hi * g), 0), g - 1)
    return a, b


@njit(cache=True, inline="always")
def _reach_span(w, wnorm, j, m, rho, gx, gy):
    """(x0, x1, y0, y1): the cells that category j's reach box (slack included) overlaps."""
    r = max(wnorm[j] - rho * m, 0.0) + _REACH_SLACK
    x0, x1 = _axis_cells(w[j, 0] - r, 1.0 - w[j, m] + r, gx)
    if m == 1:
        return x0, x1, 0, 0
    y0, y1 = _axis_cells(w[j, 1] - r, 1.0 - w[j, m + 1] + r, gy)
    return x0, x1, y0, y1


@njit(cache=True, inline="always")
def _room(most, meta):
    """Pool slots that filing one category in ``most`` cells may take (each bucket may move)."""
    return most * max(2 * meta[1], _BUCKET_MIN)


@njit(cache=True, inline="always")
def _insert(j, c, bucket, pool, meta):
    if bucket[c, _COUNT] == bucket[c, _CAP]:
        size = max(2 * bucket[c, _CAP], _BUCKET_MIN)
        end = meta[0]
        for q in range(bucket[c, _COUNT]):
            pool[end + q] = pool[bucket[c, _START] + q]
        bucket[c, _START] = end
        bucket[c, _CAP] = size
        meta[0] = end + size
        meta[1] = max(meta[1], size)
    pool[bucket[c, _START] + bucket[c, _COUNT]] = j
    bucket[c, _COUNT] += 1


@njit(cache=True, inline="always")
def _remove(j, c, bucket, pool):
    last = bucket[c, _START] + bucket[c, _COUNT] - 1
    for q in range(bucket[c, _START], last + 1):
        if pool[q] == j:
            pool[q] = pool[last]
            bucket[c, _COUNT] -= 1
            return


@njit(cache=True, inline="always")
def _file(j, gy, bucket, pool, span, meta):
    for cx in range(span[j, 0], span[j, 1] + 1):
        for cy in range(span[j, 2], span[j, 3] + 1):
            _insert(j, cx * gy + cy, bucket, pool, meta)


@njit(cache=True)
def _unfile(j, gy, bucket, pool, span):
    if span[j, 0] == -1:
        return
    for cx in range(span[j, 0], span[j, 1] + 1):
        for cy in range(span[j, 2], span[j, 3] + 1):
            _remove(j, cx * gy + cy, bucket, pool)
    span[j, 0] = -1


@njit(cache=True)
def _refile(j, w, wnorm, m, rho, gx, gy, bucket, pool, span, meta):
    """File j afresh after a CD operation set its weights (the caller made room)."""
    _unfile(j, gy, bucket, pool, span)
    span[j, 0], span[j, 1], span[j, 2], span[j, 3] = _reach_span(w, wnorm, j, m, rho, gx, gy)
    _file(j, gy, bucket, pool, span, meta)


@njit(cache=True)
def _renumber(old, new, gy, bucket, pool, span):
    """Category ``old`` becomes number ``new`` in every bucket it is filed in (CP, eq. (7))."""
    for cx in range(span[old, 0], span[old, 1] + 1):
        for cy in range(span[old, 2], span[old, 3] + 1):
            c = cx * gy + cy
            for q in range(bucket[c, _START], bucket[c, _START] + bucket[c, _COUNT]):
                if pool[q] == old:
                    pool[q] = new
    for k in range(4):
        span[new, k] = span[old, k]
    span[old, 0] = -1


@njit(cache=True, inline="always")
def _shrink(j, w, wnorm, m, rho, gx, gy, bucket, pool, span):
    """After fast learning changed w[j]: leave the cells its shrunk reach box no longer
    overlaps.

    The new span is intersected with the old one: in exact arithmetic it lies inside it, and the
    slack covers the rounding, so j stays filed wherever a point might still pass vigilance.
    """
    a0, a1, b0, b1 = _reach_span(w, wnorm, j, m, rho, gx, gy)
    x0, x1 = max(a0, span[j, 0]), min(a1, span[j, 1])
    y0, y1 = max(b0, span[j, 2]), min(b1, span[j, 3])
    if x0 == span[j, 0] and x1 == span[j, 1] and y0 == span[j, 2] and y1 == span[j, 3]:
        return
    for cx in range(span[j, 0], span[j, 1] + 1):
        for cy in range(span[j, 2], span[j, 3] + 1):
            if cx < x0 or cx > x1 or cy < y0 or cy > y1:
                _remove(j, cx * gy + cy, bucket, pool)
    span[j, 0] = x0
    span[j, 1] = x1
    span[j, 2] = y0
    span[j, 3] = y1


@njit(cache=True)
def _learn_block(x, w, wnorm, n, rho, alpha, gx, gy, bucket, pool, span, meta, most,
                 labels, changed, first):
    """Learn rows x[first:] until done, the weights are full or the pool may not hold one more
    category (filed in at most ``most`` cells); return (rows done, new n). ``changed[j]`` is
    set for a category whose weights learning changed (when ``changed`` is not empty)."""
    m = x.shape[1]
    m2 = 2 * m
    threshold = rho * m
    inp = np.empty(m2)
    passing = np.empty(max(meta[1], _BUCKET_MIN), dtype=np.int64)
    activity = np.empty(passing.shape[0])
    examined = 0
    i = first
    while i < x.shape[0]:
        if n == w.shape[0] or pool.shape[0] - meta[0] < _room(most, meta):
            break
        for k in range(m):
            inp[k] = x[i, k]
            inp[m + k] = 1.0 - x[i, k]
        cx = min(int(x[i, 0] * gx), gx - 1)
        cy = min(int(x[i, 1] * gy), gy - 1) if m > 1 else 0
        c = cx * gy + cy
        first_slot = bucket[c, _START]
        count = bucket[c, _COUNT]
        if count > passing.shape[0]:
            passing = np.empty(2 * count, dtype=np.int64)
            activity = np.empty(2 * count)
        examined += count
        # Vigilance (2) first, without a branch (which candidates pass is unpredictable), then
        # the choice function (1) for the few that passed.
        passed = 0
        if m == 2:  # the map's case, unrolled: the same sums in the same order
            i0, i1, i2, i3 = inp[0], inp[1], inp[2], inp[3]
            for q in range(first_slot, first_slot + count):
                j = pool[q]
                s = 0.0
                s += _min(i0, w[j, 0])
                s += _min(i1, w[j, 1])
                s += _min(i2, w[j, 2])
                s += _min(i3, w[j, 3])
                passing[passed] = j
                activity[passed] = s
                passed += s >= threshold
        else:
            for q in range(first_slot, first_slot + count):
                j = pool[q]
                s = 0.0
                for k in range(m2):
                    s += _min(inp[k], w[j, k])
                passing[passed] = j
                activity[passed] = s
                passed += s >= threshold
        best = -1
        best_t = -1.0
        for p in range(passed):
            j = passing[p]
            t = activity[p] / (alpha + wnorm[j])
            if t > best_t or (t == best_t and j < best):
                best_t = t
                best = j
        if best == -1:
            best = n
            s = 0.0
            for k in range(m2):
                w[best, k] = inp[k]
                s += inp[k]
            wnorm[best] = s
            n += 1
            span[best, 0], span[best, 1], span[best, 2], span[best, 3] = _reach_span(
                w, wnorm, best, m, rho, gx, gy)
            _file(best, gy, bucket, pool, span, meta)
        else:
            s = 0.0
            moved = False
            for k in range(m2):
                v = _min(inp[k], w[best, k])
                moved |= v != w[best, k]
                w[best, k] = v
                s += v
            wnorm[best] = s
            if moved:  # else |w| and so the reach box are what they were: nothing to leave
                if changed.shape[0]:
                    changed[best] = True
                _shrink(best, w, wnorm, m, rho, gx, gy, bucket, pool, span)
        labels[i] = best
        i += 1
    meta[2] += examined
    return i, n


@njit(cache=True)
def _build_index(w, wnorm, n, m, rho, gx, gy, span, most):
    """A fresh index of categories 0..n−1: each bucket with room to double, and as many free
    pool slots again past them (at least room for a few new categories in ``most`` cells)."""
    cells = gx * gy
    bucket = np.zeros((cells, 3), dtype=np.int32)
    for j in range(n):
        span[j, 0], span[j, 1], span[j, 2], span[j, 3] = _reach_span(w, wnorm, j, m, rho, gx, gy)
        for cx in range(span[j, 0], span[j, 1] + 1):
            for cy in range(span[j, 2], span[j, 3] + 1):
                bucket[cx * gy + cy, _CAP] += 2
    span[n:, 0] = -1
    used = 0
    largest = 0
    for c in range(cells):
        bucket[c, _START] = used
        largest = max(largest, bucket[c, _CAP])
        used += bucket[c, _CAP]
    meta = np.array([used, largest, 0], dtype=np.int64)
    size = used + max(used, 4 * _room(most, meta), 1024)
    pool = np.empty(size, dtype=np.int32)
    for j in range(n):
        _file(j, gy, bucket, pool, span, meta)
    return bucket, pool, meta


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
        cells = _grid_cells(self.max_size, 2 if self.dim > 1 else 1)
        self._gx = cells
        self._gy = cells if self.dim > 1 else 1
        # A reach box is at most 2(D + slack) wide on an axis (D − |R_j| on each side of R_j),
        # and an interval of width L overlaps at most floor(L·g) + 2 cells.
        per_axis = min(int(2.0 * (self.max_size + _REACH_SLACK) * cells) + 2, cells)
        self._most = per_axis * (per_axis if self.dim > 1 else 1)
        self._span = np.full((capacity, 4), -1, dtype=np.int32)
        self._examined = 0
        self._meta = np.zeros(3, dtype=np.int64)
        self._rebuild_index()

    # ---- state ------------------------------------------------------------------------------

    @property
    def n_categories(self) -> int:
        """N, the number of committed categories."""
        return self._n

    @property
    def candidates_examined(self) -> int:
        """Categories the indexed search has tested for vigilance so far: its cost, which the
        full search would put at N per point (bench/bench_fart.py prints it per point)."""
        return self._examined + int(self._meta[2])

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

    def learn_many(self, inputs: np.ndarray, *, check: bool = True,
                   changed: np.ndarray | None = None) -> np.ndarray:
        """Present the rows of ``inputs`` in order; result for result the same as ``learn``.

        ``check=False`` skips the input validation for callers whose points are already a
        C-contiguous float64 (n, M) array inside [0, 1]^M (the map learner's are).
        ``changed``: a bool array with a slot for every category there may be after (N plus
        the inputs); learning sets True each category whose weights it changed after its
        commitment, so a caller need not compare the whole map before and after.
        """
        x = self._check_points(inputs) if check else inputs
        labels = np.empty(x.shape[0], dtype=np.int64)
        if changed is not None and (changed.dtype != np.bool_ or
                                    len(changed) < self._n + x.shape[0]):
            raise ValueError(f"changed must be a bool array of at least {self._n + x.shape[0]} "
                             "slots")
        marks = _NO_MARKS if changed is None else changed
        if self.index:
            done = 0
            while done < x.shape[0]:
                done, self._n = _learn_block(
                    x, self._w, self._wnorm, self._n, self.rho, self.alpha, self._gx, self._gy,
                    self._bucket, self._pool, self._span, self._meta, self._most,
                    labels, marks, done,
                )
                if done < x.shape[0]:
                    self._make_room()
        else:
            for i in range(x.shape[0]):
                labels[i] = self._learn_reference(x[i], marks)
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

    def _learn_reference(self, x: np.ndarray, changed: np.ndarray) -> int:
        """Eqs. (1)–(3): search in order of T, mismatch reset, commit or fast learning."""
        inp = _complement_code(x)
        j = self._full_search(inp)
        if j == -1:
            j = self._append(inp)
        else:
            learnt = np.minimum(inp, self._w[j])
            if len(changed) and (learnt != self._w[j]).any():
                changed[j] = True
            self._set(j, learnt)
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
            self._rebuild_index()
            return
        _unfile(j, self._gy, self._bucket, self._pool, self._span)
        if j != last:
            self._w[j] = self._w[last]
            self._wnorm[j] = self._wnorm[last]
            _renumber(last, j, self._gy, self._bucket, self._pool, self._span)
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
        self._make_room()
        j = self._n
        self._n += 1
        self._set(j, weights)
        return j

    def _set(self, j: int, weights: np.ndarray) -> None:
        """Give category j new weights and refile it (a CD operation: its box may move)."""
        self._w[j] = weights
        self._wnorm[j] = _sum_columns(weights[None, :])[0]
        self._make_pool_room()
        _refile(j, self._w, self._wnorm, self.dim, self.rho, self._gx, self._gy,
                self._bucket, self._pool, self._span, self._meta)

    def _make_room(self) -> None:
        """Room for one more category: in the weights, and in the index's pool."""
        if self._n == self._w.shape[0]:
            extra = self._w.shape[0]
            self._w = np.concatenate([self._w, np.ones((extra, 2 * self.dim))])
            self._wnorm = np.concatenate([self._wnorm, np.zeros(extra)])
            self._span = np.concatenate([self._span, np.full((extra, 4), -1, dtype=np.int32)])
        self._make_pool_room()

    def _make_pool_room(self) -> None:
        """Room in the index's pool for filing one more category."""
        if len(self._pool) - self._meta[0] < _room(self._most, self._meta):
            self._rebuild_index()

    def _rebuild_index(self) -> None:
        """File every category afresh (tight spans), with a pool that may grow by its size."""
        self._examined += int(self._meta[2])
        self._bucket, self._pool, self._meta = _build_index(
            self._w, self._wnorm, self._n, self.dim, self.rho, self._gx, self._gy, self._span,
            self._most,
        )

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
