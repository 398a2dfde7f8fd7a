"""PAFARTNA core: the paper's properties and exact equality of the indexed and full searches."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from pafart_tools.fart import PAFARTNA
from pafart_tools.synthetic import wall_stream

RHOS = [0.5, 0.9, 0.95, 0.99, 0.999]
ALPHAS = [1e-6, 1e-3, 0.1]


def _stream(kind: str, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if kind == "walls":
        return wall_stream(n, rng)
    if kind == "uniform":
        return rng.permutation(rng.random((n, 2)))
    if kind == "lattice":
        return np.round(rng.random((n, 2)) * 100) / 100
    if kind == "repeated":
        base = rng.random((n // 10, 2))
        return base[rng.integers(0, len(base), size=n)]
    raise AssertionError(kind)


def _assert_same(a: PAFARTNA, b: PAFARTNA) -> None:
    assert a.n_categories == b.n_categories
    assert np.array_equal(a.weights, b.weights)
    assert np.array_equal(a.rectangles(), b.rectangles())


def _assert_bounds(net: PAFARTNA) -> None:
    """(4): 0 <= w_jk <= 1, and (5) in weight form: |w_j| >= rho·M, i.e. |R_j| <= (1−rho)·M."""
    w = net.weights
    assert np.all((w >= 0.0) & (w <= 1.0))
    norms = np.zeros(len(w))
    for k in range(w.shape[1]):
        norms = norms + w[:, k]
    assert np.all(norms >= net.rho * net.dim)
    rect = net.rectangles()
    assert np.all(rect[:, 0] <= rect[:, 1])


def _assert_index(net: PAFARTNA) -> None:
    """The candidate index as the kernel keeps it: category j is in the bucket of exactly the
    cells of its span, once each, and the span covers every cell its reach box
    [u − r, v + r], r = |w| − rho·M, overlaps (so no point that can pass vigilance misses it)
    and no other (but for the slack added to r), inside the grid;
    buckets fit their capacity and never share pool slots; unused rows are unfiled. Equal
    results alone cannot show a stale number left in a bucket or a bucket overrunning
    another's slots."""
    n, gx, gy, w, span = net._n, net._gx, net._gy, net._w, net._span
    members: dict[int, list[int]] = {}
    slots: set[int] = set()
    for cell in range(gx * gy):
        start, count, cap = net._bucket[cell].tolist()
        assert 0 <= count <= cap and start + cap <= net._meta[0] <= len(net._pool)
        if count:
            assert not slots & set(range(start, start + cap))
            slots |= set(range(start, start + cap))
        for j in net._pool[start : start + count].tolist():
            assert 0 <= j < n
            members.setdefault(j, []).append(cell)
    for j in range(n):
        x0, x1, y0, y1 = span[j].tolist()
        assert 0 <= x0 <= x1 < gx and 0 <= y0 <= y1 < gy
        cells = sorted(cx * gy + cy for cx in range(x0, x1 + 1) for cy in range(y0, y1 + 1))
        assert sorted(members.get(j, [])) == cells
        reach = w[j].sum() - net.rho * net.dim
        lo, hi = w[j, : net.dim] - reach, 1.0 - w[j, net.dim :] + reach
        # and no wider than the reach box with its slack (1e-9, and a hair for |w|'s rounding)
        slack = max(reach, 0.0) - reach + 1e-9 + 1e-12
        for axis, g, (a, b) in ((0, gx, (x0, x1)), (1, gy, (y0, y1)))[: min(net.dim, 2)]:
            cell = lambda t, g=g: min(max(int(np.floor(t * g)), 0), g - 1)  # noqa: E731
            assert cell(lo[axis] - slack) <= a <= cell(lo[axis])
            assert cell(hi[axis]) <= b <= cell(hi[axis] + slack)
    assert (span[n:, 0] == -1).all()
    assert net._meta[1] == net._bucket[:, 2].max()  # the largest capacity, which sizes buffers


# ---- construction and input checks -----------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rho": -0.1}, r"^rho must lie in \[0, 1\]"),
        ({"rho": 1.5}, r"^rho must lie in \[0, 1\]"),
        ({"rho": float("nan")}, r"^rho must lie in \[0, 1\]"),
        ({"alpha": 0.0}, "^alpha must be > 0"),
        ({"alpha": -1.0}, "^alpha must be > 0"),
        ({"dim": 0}, "^dim must be an integer >= 1"),
    ],
)
def test_bad_parameters_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PAFARTNA(**kwargs)


@pytest.mark.parametrize("rho", [0.0, 1.0])
def test_vigilance_at_either_end_of_its_range_is_accepted(rho: float) -> None:
    """rho in [0, 1], ends included (eq. (2)): rho = 0 makes one category of everything,
    rho = 1 a category per distinct input."""
    net = PAFARTNA(rho=rho)
    for x in ([0.1, 0.1], [0.9, 0.8], [0.1, 0.1]):
        net.learn(x)
    assert net.n_categories == (1 if rho == 0.0 else 2)


def test_the_choice_parameter_defaults_to_the_papers() -> None:
    """alpha = 0.001, the choice parameter of T_j (Section II), as docs/parameters.md gives
    it for the models built on this class."""
    assert PAFARTNA().alpha == 0.001


@pytest.mark.parametrize(
    "bad", [[0.5, 1.2], [-0.1, 0.3], [np.nan, 0.5], [0.5], [[0.1, 0.2]], [0.1, 0.2, 0.3]]
)
def test_bad_inputs_are_refused_and_learn_nothing(bad: list) -> None:
    net = PAFARTNA(rho=0.9)
    net.learn([0.3, 0.3])
    with pytest.raises(ValueError):
        net.learn(bad)
    with pytest.raises(ValueError):
        net.learn_many(np.array([[0.2, 0.2], [np.nan, 0.1]]))
    assert net.n_categories == 1
    assert np.array_equal(net.weights, [[0.3, 0.3, 0.7, 0.7]])


def test_weights_are_read_only() -> None:
    net = PAFARTNA(rho=0.9)
    net.learn([0.3, 0.4])
    with pytest.raises(ValueError):
        net.weights[0, 0] = 0.0


def test_queries_do_not_learn() -> None:
    net = PAFARTNA(rho=0.8)
    net.learn_many(_stream("uniform", 200, 3))
    before = net.weights.copy()
    for x in _stream("uniform", 50, 4):
        j = net.winner(x)
        t, m = net.choice(x), net.match(x)
        passes = m >= net.rho
        if j >= 0:
            assert passes[j] and t[j] == t[passes].max()
        else:
            assert not passes.any()
    assert np.array_equal(net.weights, before)


# ---- exact equality of the indexed search with the paper's full search -----------------------


@pytest.mark.parametrize("kind", ["walls", "uniform", "lattice", "repeated"])
@pytest.mark.parametrize("rho", RHOS)
@pytest.mark.parametrize("alpha", ALPHAS)
def test_indexed_equals_full_search(kind: str, rho: float, alpha: float) -> None:
    x = _stream(kind, 1500, seed=int(rho * 1000) + len(kind))
    fast, slow = PAFARTNA(rho=rho, alpha=alpha), PAFARTNA(rho=rho, alpha=alpha, index=False)
    assert np.array_equal(fast.learn_many(x), slow.learn_many(x))
    _assert_same(fast, slow)


@settings(max_examples=40, deadline=None)
@given(rho=st.sampled_from(RHOS), index=st.booleans(), seed=st.integers(0, 2**32 - 1),
       batches=st.lists(st.integers(1, 60), min_size=1, max_size=6))
def test_changed_marks_exactly_the_categories_whose_weights_moved(rho: float, index: bool,
                                                                  seed: int,
                                                                  batches: list) -> None:
    """What a caller would find comparing the map before and after, neither more nor less:
    a category that resonated without growing (the point inside its box) is not marked."""
    rng = np.random.default_rng(seed)
    net = PAFARTNA(rho=rho, index=index, capacity=16)
    for size in batches:
        x = np.round(rng.random((size, 2)) * 20) / 20  # a lattice: repeats resonate unmoved
        before = net.weights.copy()
        changed = np.zeros(net.n_categories + size, dtype=bool)
        labels = net.learn_many(x, changed=changed)
        moved = (net.weights[: len(before)] != before).any(axis=1)
        assert np.array_equal(changed[: len(before)], moved)
        for j in range(len(before), net.n_categories):  # new: moved from the point it began as
            first = x[np.flatnonzero(labels == j)[0]]
            assert changed[j] == (net.weights[j] != np.concatenate([first, 1 - first])).any()
        assert not changed[net.n_categories:].any()
    with pytest.raises(ValueError, match=f"^changed must be a bool array of at least "
                                         f"{net.n_categories + 3} slots$"):
        net.learn_many(np.zeros((3, 2)), changed=np.zeros(net.n_categories, dtype=bool))


@pytest.mark.parametrize("rho", [0.5, 0.99])
def test_signed_zeros_learn_the_full_searchs_bits(rho: float) -> None:
    """−0.0 is a valid coordinate; a min that kept the input's zero where np.minimum keeps the
    weight's would leave weights equal as numbers but not as bits."""
    x = np.array([[-0.0, 0.5], [0.0, 0.5], [-0.0, -0.0], [1.0, -0.0], [0.0, 0.0], [-0.0, 1.0]])
    fast, slow = PAFARTNA(rho=rho), PAFARTNA(rho=rho, index=False)
    assert np.array_equal(fast.learn_many(x), slow.learn_many(x))
    assert np.array_equal(fast.weights.view(np.int64), slow.weights.view(np.int64))


@pytest.mark.parametrize("index", [True, False])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_a_match_of_exactly_rho_m_passes_vigilance(dim: int, index: bool) -> None:
    """Eq. (2) is |I ∧ w_J| >= rho·M: a match on the threshold to the bit resonates. From the
    box at 0.5, the input 0 matches 0.5·M exactly (0 + 0.5 per pair, summed exactly)."""
    net = PAFARTNA(dim=dim, rho=0.5, index=index)
    net.learn(np.full(dim, 0.5))
    assert net.learn(np.zeros(dim)) == 0 and net.n_categories == 1
    assert net.weights[0].tolist() == [0.0] * dim + [0.5] * dim


@pytest.mark.parametrize("dim", [1, 3, 4])
def test_other_dimensions_equal_full_search(dim: int) -> None:
    x = np.random.default_rng(dim).random((800, dim))
    fast, slow = PAFARTNA(dim=dim, rho=0.85), PAFARTNA(dim=dim, rho=0.85, index=False)
    assert np.array_equal(fast.learn_many(x), slow.learn_many(x))
    _assert_same(fast, slow)


def test_learn_many_equals_learn_row_by_row() -> None:
    x = _stream("walls", 3000, 11)
    batch, single = PAFARTNA(rho=0.99, capacity=16), PAFARTNA(rho=0.99, capacity=16)
    labels = batch.learn_many(x)
    assert [single.learn(row) for row in x] == labels.tolist()
    _assert_same(batch, single)


_unit = st.floats(0.0, 1.0, allow_nan=False)
_point = st.tuples(_unit, _unit)
_op = st.one_of(
    st.tuples(st.just("learn"), st.lists(_point, min_size=1, max_size=40)),
    st.tuples(st.just("prune"), st.integers(0, 10_000), st.booleans()),
    st.tuples(st.just("update"), st.integers(0, 10_000), _point, _point),
    st.tuples(st.just("create"), _point, _point),
)


def _apply(net: PAFARTNA, op: tuple) -> object:
    """Apply one operation; CD operations that the bounds refuse are refused on both networks."""
    kind = op[0]
    if kind == "learn":
        return net.learn_many(np.array(op[1])).tolist()
    if kind == "create":
        lo, hi = np.sort(np.array([op[1], op[2]]), axis=0)
        centre = (lo + hi) / 2
        half = (hi - lo) / 2 * min(1.0, net.max_size / max((hi - lo).sum(), 1e-300))
        lo, hi = centre - half, centre + half
    elif net.n_categories == 0:
        return None
    else:
        j = op[1] % net.n_categories
        if kind == "prune":
            return net.prune(j, preserve_order=op[2])
        lo, hi = np.sort(np.array([op[2], op[3]]), axis=0)
    try:
        return net.direct_create(lo, hi) if kind == "create" else net.direct_update(j, lo, hi)
    except ValueError as exc:
        return str(exc)


@settings(max_examples=60, deadline=None)
@given(rho=st.sampled_from(RHOS), ops=st.lists(_op, min_size=1, max_size=25))
def test_indexed_equals_full_search_with_cd_operations(rho: float, ops: list) -> None:
    fast, slow = PAFARTNA(rho=rho, capacity=16), PAFARTNA(rho=rho, index=False, capacity=16)
    for op in ops:
        assert _apply(fast, op) == _apply(slow, op)
        _assert_same(fast, slow)
        _assert_bounds(fast)
        _assert_index(fast)


def test_indexed_equals_full_search_through_index_rebuilds(monkeypatch) -> None:
    """Thousands of small categories overflow the index's pool again and again; each rebuild
    files every category afresh, in every cell of its reach span, and learning goes on the
    same as the full search; the count of candidates examined goes on across rebuilds."""
    rebuilds = []
    rebuild = PAFARTNA._rebuild_index
    monkeypatch.setattr(PAFARTNA, "_rebuild_index", lambda net: (rebuilds.append(net.n_categories),
                                                                 rebuild(net)))
    points = np.random.default_rng(11).uniform(0, 1, (3000, 2))
    fast, slow = PAFARTNA(rho=0.995), PAFARTNA(rho=0.995, index=False)
    examined = 0
    for x in points:
        assert fast.learn(x) == slow.learn(x)
        assert fast.candidates_examined >= examined
        examined = fast.candidates_examined
    assert len(rebuilds) > 5 and rebuilds[-1] > 1000
    _assert_same(fast, slow)
    _assert_index(fast)


# ---- Theorem 1 and Theorem 2 -------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    rho=st.sampled_from(RHOS),
    alpha=st.sampled_from(ALPHAS),
    points=st.lists(_point, min_size=1, max_size=120),
)
def test_c1_c2_c3_rectangles_grow_and_are_smallest_boxes(
    rho: float, alpha: float, points: list
) -> None:
    net = PAFARTNA(rho=rho, alpha=alpha)
    x = np.array(points)
    members: dict[int, list[int]] = {}
    for i, row in enumerate(x):
        before = net.weights.copy()
        n_before = net.n_categories
        j = net.learn(row)
        after = net.weights
        # C1: nothing shrinks (u_j and v_j^c only decrease); only category j can change.
        assert np.all(after[:n_before] <= before)
        others = np.arange(n_before) != j
        assert np.array_equal(after[:n_before][others], before[others])
        if j == n_before:  # C3: a new category is the point FAR (x, x^c)
            assert np.array_equal(net.weights[j], np.concatenate([row, 1 - row]))
        else:
            assert j < n_before
        members.setdefault(j, []).append(i)
        _assert_bounds(net)  # C2
    # C1: each R_j is the smallest box holding its associated inputs.
    for j, idx in members.items():
        assoc = x[idx]
        expected = np.concatenate([assoc.min(0), 1.0 - assoc.max(0)])
        assert np.array_equal(net.weights[j], expected)


@settings(max_examples=30, deadline=None)
@given(
    rho=st.sampled_from(RHOS),
    lattice=st.lists(st.tuples(st.integers(0, 100), st.integers(0, 100)), min_size=1, max_size=150),
)
def test_c4_second_presentation_changes_nothing(rho: float, lattice: list) -> None:
    """C4, conservative limit: presenting the training set again leaves every weight unchanged."""
    x = np.array(lattice) / 100.0
    net = PAFARTNA(rho=rho, alpha=1e-9)
    net.learn_many(x)
    weights = net.weights.copy()
    net.learn_many(x[::-1])
    assert np.array_equal(net.weights, weights)


@pytest.mark.parametrize("rho", [0.5, 0.9, 0.99])
def test_c5_categories_stay_bounded_on_an_unbounded_stream(rho: float) -> None:
    """C5: once every point of a bounded (finite) region has been seen, no category is born."""
    rng = np.random.default_rng(5)
    region = np.stack(np.meshgrid(np.arange(41), np.arange(41)), -1).reshape(-1, 2) / 40.0
    net = PAFARTNA(rho=rho)
    net.learn_many(rng.permutation(region))
    bound = net.n_categories
    for _ in range(30):
        net.learn_many(region[rng.integers(0, len(region), size=5000)])
        assert net.n_categories == bound
    assert bound <= len(region)


def test_repeated_input_selects_the_same_category() -> None:
    """Theorem 2's proof of C4: an immediate re-presentation resonates with the same category."""
    x = _stream("uniform", 2000, 9)
    net = PAFARTNA(rho=0.9, alpha=0.1)
    for row in x:
        j = net.learn(row)
        w = net.weights.copy()
        assert net.learn(row) == j
        assert np.array_equal(net.weights, w)


# ---- Lemma 1 and pruning -------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    rho=st.sampled_from(RHOS),
    seed=st.integers(0, 2**32 - 1),
    keep=st.lists(st.booleans(), min_size=1, max_size=400),
)
def test_lemma1_subset_rebuilt_from_its_inputs(rho: float, seed: int, keep: list) -> None:
    x = _stream("walls", 400, seed)
    full = PAFARTNA(rho=rho)
    labels = full.learn_many(x)
    chosen = [j for j in range(full.n_categories) if keep[j % len(keep)]]
    subset = PAFARTNA(rho=rho)
    subset.learn_many(x[np.isin(labels, chosen)])
    assert np.array_equal(subset.weights, full.weights[chosen])


@pytest.mark.parametrize("rho", [0.9, 0.99])
def test_prune_preserving_order_equals_a_network_that_never_had_it(rho: float) -> None:
    first, later = _stream("lattice", 1500, 21), _stream("lattice", 1500, 22)
    net = PAFARTNA(rho=rho)
    labels = net.learn_many(first)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = int(rng.integers(0, net.n_categories))
        survivors = [j for j in range(net.n_categories) if j != q]
        kept = labels != q
        first, labels = first[kept], labels[kept]
        labels = labels - (labels > q)
        net.prune(q, preserve_order=True)
        never_had = PAFARTNA(rho=rho)
        never_had.learn_many(first)
        assert len(survivors) == net.n_categories
        _assert_same(net, never_had)
    assert np.array_equal(net.learn_many(later), never_had.learn_many(later))
    _assert_same(net, never_had)


def test_prune_moves_the_last_category_into_the_hole() -> None:
    """Eqs. (6)–(7): w_j := w_N, then N := N − 1."""
    net = PAFARTNA(rho=0.99)
    net.learn_many(_stream("uniform", 300, 1))
    before = net.weights.copy()
    net.prune(3)
    expected = before[:-1].copy()
    expected[3] = before[-1]
    assert np.array_equal(net.weights, expected)
    net.prune(net.n_categories - 1)
    assert np.array_equal(net.weights, expected[:-1])


# ---- CDU and CDC ---------------------------------------------------------------------------------


def test_direct_update_shrinks_grows_and_displaces() -> None:
    net = PAFARTNA(rho=0.8)
    j = net.direct_create([0.2, 0.2], [0.3, 0.3])
    assert net.weights[j].tolist() == [0.2, 0.2, 1 - 0.3, 1 - 0.3]
    boxes = [([0.22, 0.21], [0.25, 0.29]), ([0.15, 0.15], [0.3, 0.3]), ([0.6, 0.6], [0.7, 0.8])]
    for lo, hi in boxes:
        net.direct_update(j, lo, hi)
        assert np.allclose(net.rectangles()[j], [lo, hi], atol=1e-15)
    # Learning resumes from the new box (Section III-B): a point inside changes nothing.
    assert net.learn([0.65, 0.7]) == j
    assert np.allclose(net.rectangles()[j], [[0.6, 0.6], [0.7, 0.8]], atol=1e-15)


@pytest.mark.parametrize(
    ("lower", "upper", "message"),
    [
        ([0.1, 0.1], [0.5, 0.5], r"\(5\)"),
        ([-0.1, 0.1], [0.0, 0.2], r"\(4\)"),
        ([0.9, 0.9], [1.05, 0.95], r"\(4\)"),
        ([0.3, 0.3], [0.2, 0.4], "exceeds upper"),
        ([0.3, np.nan], [0.3, 0.4], "finite"),
        ([0.3], [0.4], "shape"),
    ],
)
def test_cd_operations_refuse_boxes_that_break_4_or_5(lower, upper, message) -> None:
    net = PAFARTNA(rho=0.8)
    j = net.direct_create([0.2, 0.2], [0.3, 0.3])
    with pytest.raises(ValueError, match=message):
        net.direct_update(j, lower, upper)
    with pytest.raises(ValueError, match=message):
        net.direct_create(lower, upper)
    assert net.n_categories == 1
    assert net.weights[0].tolist() == [0.2, 0.2, 1 - 0.3, 1 - 0.3]


@pytest.mark.parametrize(
    ("lower", "upper", "message"),
    [
        ([0.1, 0.1], [0.5, 0.5],
         "box size 0.8 exceeds (1 - rho)·M = 0.4: it breaks the size bound (5)"),
        ([-0.1, 0.1], [0.0, 0.2], "box [[-0.1, 0.1], [0.0, 0.2]] leaves [0, 1]^M: its weights "
                                  "break (4)"),
        ([0.3, 0.3], [0.2, 0.4], "lower corner [0.3, 0.3] exceeds upper corner [0.2, 0.4]"),
        ([0.3, np.nan], [0.3, 0.4], "lower must be finite, got [0.3, nan]"),
        ([0.3, 0.3], [0.3, np.inf], "upper must be finite, got [0.3, inf]"),
        ([0.3], [0.4], "lower must have shape (2,), got (1,)"),
        ([0.3, 0.3], [0.4], "upper must have shape (2,), got (1,)"),
    ],
)
def test_a_refused_box_says_which_rule_it_breaks_in_full(lower, upper, message) -> None:
    """The whole message, so that a user can act on it: the numbers, the rule, eq. (4)/(5)."""
    net = PAFARTNA(rho=0.8)
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        net.direct_create(lower, upper)


@pytest.mark.parametrize(("lower", "upper"), [
    ([0.0, 0.0], [0.0, 0.0]),  # weights (0, 0, 1, 1): on the edges of (4)
    ([1.0, 1.0], [1.0, 1.0]),  # (1, 1, 0, 0)
    ([0.25, 0.25], [0.5, 0.5]),  # size 0.5 = (1 - rho)·M exactly: on the edge of (5)
])
def test_boxes_on_the_edges_of_4_and_5_are_taken(lower, upper) -> None:
    net = PAFARTNA(rho=0.75)
    j = net.direct_create(lower, upper)
    assert net.rectangles()[j].tolist() == [lower, upper]


def test_a_refused_input_names_its_first_row_out_of_the_unit_square() -> None:
    net = PAFARTNA(rho=0.8)
    for inputs, message in (([[0.0, 1.0], [0.2, 1.5], [-1.0, 0.5]],  # 0 and 1 are in it
                             "input row 1 = [0.2, 1.5] is not in [0, 1]^2"),
                            ([[0.1, 0.2, 0.3]], "inputs must have shape (n, 2), got (1, 3)")):
        with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
            net.learn_many(np.array(inputs))


def test_bad_category_index_is_refused() -> None:
    net = PAFARTNA(rho=0.8)
    net.learn([0.1, 0.1])
    for j in (-1, 1, 1.0):
        with pytest.raises(ValueError,
                           match=f"^{re.escape(f'category index must be in 0..0, got {j!r}')}$"):
            net.prune(j)


def test_a_network_shows_its_parameters_and_size() -> None:
    net = PAFARTNA(rho=0.8)
    net.learn([0.1, 0.1])
    assert repr(net) == "PAFARTNA(dim=2, rho=0.8, alpha=0.001, n_categories=1, index=True)"


@pytest.mark.parametrize(("stream", "rho"), [("uniform", 0.9), ("uniform", 0.97),
                                             ("noisy walls", 0.99)])
def test_learning_equals_artlib_fuzzy_art(stream: str, rho: float) -> None:
    """An independent Fuzzy ART (artlib's, fast learning: beta = 1) learns the same categories,
    bit for bit and in the same order, on a prefix of a stream (artlib is slow: 1.5 ms a point)."""
    from artlib import FuzzyART

    rng = np.random.default_rng(8)
    x = rng.random((1500, 2)) if stream == "uniform" else \
        wall_stream(1500, rng, noise=0.002)
    reference = FuzzyART(rho=rho, alpha=0.001, beta=1.0)
    reference.fit(np.concatenate([x, 1.0 - x], axis=1), max_iter=1, leave_progress_bar=False)
    net = PAFARTNA(dim=2, rho=rho, alpha=0.001)
    net.learn_many(x)
    assert net.n_categories == len(reference.W) > 10
    assert np.array_equal(net.weights, np.array(reference.W))



@settings(max_examples=60, deadline=None)
@given(rho=st.sampled_from([0.9, 0.95]), seed=st.integers(0, 2**32 - 1),
       ops=st.lists(_op, min_size=1, max_size=30))
def test_a_network_at_exactly_full_capacity_still_equals_full_search(rho: float, seed: int,
                                                                     ops: list) -> None:
    """16 categories in arrays of 16: the index's links use every slot, none spare (mutmut: a
    link that wrote one slot past a list's end survived while a spare slot took the write)."""
    fast, slow = PAFARTNA(rho=rho, capacity=16), PAFARTNA(rho=rho, index=False, capacity=16)
    rng = np.random.default_rng(seed)
    for net in (fast, slow):
        for k in range(16):
            cx, cy = (k % 4 + rng.uniform(0.1, 0.4)) / 4, (k // 4 + rng.uniform(0.1, 0.4)) / 4
            net.direct_create([cx, cy], [cx + 0.01, cy + 0.01])
        rng = np.random.default_rng(seed)
    assert fast.n_categories == 16
    moves = np.random.default_rng(seed + 1)
    for _ in range(8):  # refile categories into other cells while no slot is spare
        j = int(moves.integers(16))
        lo = moves.uniform(0, 0.95, size=2)
        assert _apply(fast, ("update", j, lo, lo + 0.01)) == \
            _apply(slow, ("update", j, lo, lo + 0.01))
        _assert_same(fast, slow)
    for op in ops:
        assert _apply(fast, op) == _apply(slow, op)
        _assert_same(fast, slow)


@pytest.mark.parametrize("short", [False, True])
def test_the_pool_room_kept_for_one_filing_is_enough_when_every_bucket_moves(short: bool) -> None:
    """The index keeps room for filing one category before each operation (``_room``: its
    ``most`` cells, each bucket moving to twice the largest capacity). Here a category is filed
    in 9 full buckets of the largest capacity, all of which move, when the pool's free slots
    are exactly that room (the filing fits to the last slot: a bucket grown three times would
    write past the pool) or, ``short``, a filing less (the index is rebuilt first: a smaller
    room would write past it). The index and the results stay those of the full search."""
    fast, slow = PAFARTNA(rho=0.99), PAFARTNA(rho=0.99, index=False)
    point = np.array([0.5, 0.5])  # its reach box covers 3 × 3 cells

    def free() -> int:
        return len(fast._pool) - int(fast._meta[0])

    def room() -> int:
        return fast._most * max(2 * int(fast._meta[1]), 4)

    def create(lo, hi) -> None:
        assert fast.direct_create(lo, hi) == slow.direct_create(lo, hi)

    assert fast._most == 9
    for _ in range(20):
        create(point, point)
    fast._rebuild_index()  # 9 buckets of 20, capacity 40
    for _ in range(20):
        create(point, point)  # now full
    centres = [(c + 0.5) / fast._gx for c in range(1, fast._gx - 1, 3)]
    far_away = [(x, y) for x in centres for y in centres if max(abs(x - 0.5), abs(y - 0.5)) > 0.08]
    for x, y in far_away:  # each in 9 cells of its own: 9 new buckets of 4 slots
        if free() - 36 < room():
            break
        create(np.array([x, y]), np.array([x, y]))
    assert free() == room() == 9 * 2 * 40
    if short:
        create(np.array([0.9, 0.1]), np.array([0.9, 0.1]))
        assert free() < room()
    create(point, point)  # 9 buckets of 40 move to 80 slots each
    assert (free() == 0) != short
    _assert_index(fast)
    _assert_same(fast, slow)
    for x in np.random.default_rng(3).uniform(0.45, 0.55, (50, 2)):
        assert fast.learn(x) == slow.learn(x)
    _assert_index(fast)
    _assert_same(fast, slow)


@pytest.mark.parametrize("rho", [0.875, 0.9375])
def test_a_reach_box_a_hair_past_its_cells_is_filed_within_the_room_kept(rho: float) -> None:
    """Where 2D·g is a whole number (D = 1/4 on 4 cells a side, 1/8 on 8), a point category's
    reach box, 2D plus twice the slack wide, spans 4 cells a side when it starts a hair before
    a cell boundary: ``_most``, the cells one filing may take (which the pool's room is kept
    for), counts them (mutmut: the slack taken off, not added, counted 3 a side)."""
    fast, slow = PAFARTNA(rho=rho), PAFARTNA(rho=rho, index=False)
    point = np.full(2, 0.5 - 1e-10)
    assert fast.direct_create(point, point) == slow.direct_create(point, point) == 0
    x0, x1, y0, y1 = fast._span[0]
    assert (x1 - x0 + 1, y1 - y0 + 1) == (4, 4)
    assert fast._most >= 16
    for x in np.random.default_rng(5).uniform(0.2, 0.8, (300, 2)):
        assert fast.learn(x) == slow.learn(x)
    _assert_index(fast)
    _assert_same(fast, slow)


@settings(max_examples=300, deadline=None)
@given(size=st.floats(-5.0, 0.0).map(lambda e: 10.0**e), axes=st.sampled_from([1, 2, 3]))
@example(size=1 / 1024, axes=2)  # the edge of the 1,024-cell cap
@example(size=0.003, axes=2)  # widened, by less than 2
def test_candidate_cells_are_as_documented(size: float, axes: int) -> None:
    """The grid fart.py documents: cells of side D = (1 − rho)·M, widened up to 2D so that
    the grid fits 64 Ki cells, at most 1,024 per axis (tuning only; every grid gives the full
    search's results, which the other tests check)."""
    from pafart_tools.fart import _grid_cells

    cells = _grid_cells(size, axes)
    assert 1 <= cells <= 1024
    if size * 1024 <= 1.0:
        assert cells == 1024
        return
    assert cells <= 1.0 / size  # no cell narrower than D
    at_d = int(1.0 / size)
    if at_d**axes <= 64 * 1024:
        assert cells == at_d  # side D: it fits
    else:  # as many cells as fit, or of side 2D if even those would be narrower
        fit = (64 * 1024) ** (1.0 / axes)
        if 1.0 / size / fit <= 2.0:
            assert abs(cells - int(fit)) <= 1 and cells**axes <= 64 * 1024
        else:
            assert abs(cells - int(1.0 / (2 * size))) <= 1


def test_candidates_examined_are_the_categories_filed_where_each_point_falls() -> None:
    """The counter is the search's cost, exactly: nothing is filed before the first point,
    then the one category it made is the only candidate in its cell, once per point."""
    net = PAFARTNA(dim=2, rho=0.9)
    net.learn_many(np.array([[0.5, 0.5]]))
    assert net.candidates_examined == 0
    net.learn_many(np.array([[0.5, 0.5], [0.5, 0.5]]))
    assert net.n_categories == 1 and net.candidates_examined == 2


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("rho", [0.9, 0.99])
def test_the_index_holds_in_every_dimension(dim: int, rho: float) -> None:
    """The index's invariant while a network of 1, 2 or 3 dimensions learns (cells are cut
    along the first two axes), with its categories the full search's."""
    x = np.random.default_rng(dim).random((3000, dim))
    fast, slow = PAFARTNA(dim=dim, rho=rho), PAFARTNA(dim=dim, rho=rho, index=False)
    for part in np.array_split(x, 6):
        before, examined = fast.n_categories, fast.candidates_examined
        assert np.array_equal(fast.learn_many(part), slow.learn_many(part))
        # a point that resonated examined at least the category it chose
        assert fast.candidates_examined - examined >= len(part) - (fast.n_categories - before)
        _assert_same(fast, slow)
        _assert_index(fast)
