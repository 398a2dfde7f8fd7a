"""Learning speed of PAFARTNA: indexed numba search, full numpy search, and artlib's FuzzyART.

    python bench/bench_fart.py [--sizes 20000 100000] [--rhos 0.95 0.99 0.999]
                               [--streams clean noisy]

Every path learns the same wall-like stream (pafart_tools.synthetic.wall_stream, seed 1):
``clean`` with 0.001 noise, ``noisy`` with 0.002 (about a tenth of the category size budget
D = (1 − rho)·M at rho 0.99, closer to a real laser). The slow paths learn only a prefix of it
(--full-limit, --artlib-limit points) so the table finishes in minutes; each is checked to give
exactly the categories of the indexed path on that prefix. ``cand/pt`` is the mean number of
candidates a point of the stream examines in the learnt index (the final map: an upper bound
for the points seen while it grew).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from pafart_tools.fart import PAFARTNA
from pafart_tools.synthetic import wall_stream


def _rate(fn, n: int, repeat: int = 1) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return n / best


def _artlib(x: np.ndarray, rho: float, alpha: float) -> tuple[float, np.ndarray] | None:
    try:
        from artlib import FuzzyART
    except ImportError:
        return None
    model = FuzzyART(rho, alpha, 1.0)
    coded = np.hstack([x, 1.0 - x])
    start = time.perf_counter()
    model.partial_fit(coded, match_tracking="MT~")  # the paper's plain search, no match tracking
    rate = len(x) / (time.perf_counter() - start)
    return rate, np.asarray(model.W)


def _candidates(net: PAFARTNA, x: np.ndarray) -> float:
    """Mean candidates a point of ``x`` examines in the learnt index: the categories whose lower
    corner lies in the 3 x 3 cells around it (before any vigilance test)."""
    per_cell = np.zeros(net._gx * net._gy)
    for j in range(net.n_categories):
        per_cell[net._cell[j]] += 1
    grid = per_cell.reshape(net._gx, net._gy)
    padded = np.pad(grid, 1)
    window = sum(padded[1 + dx : 1 + dx + net._gx, 1 + dy : 1 + dy + net._gy]
                 for dx in (-1, 0, 1) for dy in (-1, 0, 1))
    cx = np.minimum((x[:, 0] * net._gx).astype(int), net._gx - 1)
    cy = np.minimum((x[:, 1] * net._gy).astype(int), net._gy - 1)
    return float(window[cx, cy].mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20_000, 100_000])
    parser.add_argument("--rhos", type=float, nargs="+", default=[0.95, 0.99, 0.999])
    parser.add_argument("--alpha", type=float, default=0.001)
    parser.add_argument("--full-limit", type=int, default=20_000)
    parser.add_argument("--artlib-limit", type=int, default=3_000)
    parser.add_argument("--streams", nargs="+", default=["clean", "noisy"],
                        choices=["clean", "noisy"])
    args = parser.parse_args()

    PAFARTNA(rho=0.9).learn_many(np.random.default_rng(0).random((10, 2)))  # load the cache
    print(f"# {platform.processor() or platform.machine()}, {platform.python_version()}, "
          f"numpy {np.__version__}; points/s (higher is better)")
    header = (f"{'stream':>6} {'points':>8} {'rho':>6} {'N':>7} {'cand/pt':>8} {'indexed':>12} "
              f"{'full':>10} {'artlib':>9} {'idx/full':>9} {'idx/artlib':>10}  identical")
    print(header)
    print("-" * len(header))
    for stream, n in ((s, n) for s in args.streams for n in args.sizes):
        x = wall_stream(n, np.random.default_rng(1), noise=0.001 if stream == "clean" else 0.002)
        for rho in args.rhos:
            nets: list[PAFARTNA] = []

            def indexed(rho=rho, x=x, nets=nets) -> None:
                nets.append(PAFARTNA(rho=rho, alpha=args.alpha))
                nets[-1].learn_many(x)

            fast = _rate(indexed, n, repeat=3)
            net = nets[-1]

            prefix = x[: args.full_limit]
            ref = PAFARTNA(rho=rho, alpha=args.alpha, index=False)
            full = _rate(lambda ref=ref, prefix=prefix: ref.learn_many(prefix), len(prefix))
            prefix_net = PAFARTNA(rho=rho, alpha=args.alpha)
            prefix_net.learn_many(prefix)
            same = np.array_equal(ref.weights, prefix_net.weights)

            art = _artlib(x[: args.artlib_limit], rho, args.alpha)
            if art is not None:
                art_net = PAFARTNA(rho=rho, alpha=args.alpha)
                art_net.learn_many(x[: args.artlib_limit])
                same = same and np.array_equal(art[1], art_net.weights)
            art_rate = f"{art[0]:9.0f}" if art else f"{'-':>9}"
            art_ratio = f"{fast / art[0]:10.0f}" if art else f"{'-':>10}"
            print(f"{stream:>6} {n:8d} {rho:6.3f} {net.n_categories:7d} {_candidates(net, x):8.1f} "
                  f"{fast:12.0f} {full:10.0f} {art_rate} {fast / full:9.0f} {art_ratio}  "
                  f"{'yes' if same else 'NO'}")
    print(f"# full search on the first {args.full_limit} points, artlib on the first "
          f"{args.artlib_limit}; identical = same weights as the indexed path on those prefixes")


if __name__ == "__main__":
    main()
