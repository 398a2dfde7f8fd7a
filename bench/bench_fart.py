"""Learning speed of PAFARTNA: indexed numba search, full numpy search, and artlib's FuzzyART.

    python bench/bench_fart.py [--sizes 20000 200000] [--rhos 0.95 0.99 0.999]
                               [--streams clean noisy] [--baseline REV]

Every path learns the same wall-like stream (pafart_tools.synthetic.wall_stream, seed 1):
``clean`` with 0.001 noise, ``noisy`` with 0.002 (about a tenth of the category size budget
D = (1 − rho)·M at rho 0.99, closer to a real laser). ``cand/pt`` is the number of categories
the indexed search tested for vigilance per point while it learnt (the full search tests N).
The slow paths learn only a prefix of the stream (--full-limit, --artlib-limit points) so the
table finishes in minutes; ``=full`` says whether the indexed path learnt exactly the full
search's weights on that prefix (it must), ``=artlib`` whether artlib did. artlib tests
vigilance as |I ∧ w|/M >= rho where this package tests |I ∧ w| >= rho·M (the paper's |I| = M
taken exactly): on a stream where a match lands on rho to the last bit the two can round
differently, so ``no`` there is a tie of the test, not a different algorithm.

``--baseline REV`` also times pafart_tools/fart.py as it was at git revision REV, in the same
run, on the same points, the two timed turn about (``base``), and checks it learnt the same
weights (in ``=full``).
"""

from __future__ import annotations

import argparse
import importlib.util
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pafart_tools.fart import PAFARTNA
from pafart_tools.synthetic import wall_stream


def _rates(fns, n: int, repeat: int = 1) -> list[tuple[float, object]]:
    """(n / the best of ``repeat`` timings, what its last call returned) for each of fns,
    timed turn about: this machine's speed drifts by tens of per cent within a minute, so
    one after the other they would compare moments, not code."""
    best = [np.inf] * len(fns)
    results: list[object] = [None] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            start = time.perf_counter()
            results[k] = fn()
            best[k] = min(best[k], time.perf_counter() - start)
    return [(n / b, r) for b, r in zip(best, results, strict=True)]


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


def _baseline(rev: str):
    """PAFARTNA as pafart_tools/fart.py was at ``rev``, loaded from a file of its own."""
    root = Path(__file__).resolve().parent.parent
    source = subprocess.run(["git", "-C", str(root), "show", f"{rev}:pafart_tools/fart.py"],
                            check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp(prefix="bench_fart_")) / "fart_baseline.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("fart_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["fart_baseline"] = module
    spec.loader.exec_module(module)
    return module.PAFARTNA


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20_000, 200_000])
    parser.add_argument("--rhos", type=float, nargs="+", default=[0.95, 0.99, 0.999])
    parser.add_argument("--alpha", type=float, default=0.001)
    parser.add_argument("--full-limit", type=int, default=20_000)
    parser.add_argument("--artlib-limit", type=int, default=3_000)
    parser.add_argument("--streams", nargs="+", default=["clean", "noisy"],
                        choices=["clean", "noisy"])
    parser.add_argument("--baseline", metavar="REV", help="also time fart.py at git REV")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many (default 3)")
    args = parser.parse_args()

    Base = _baseline(args.baseline) if args.baseline else None
    warm = wall_stream(2000, np.random.default_rng(0))
    for cls in (PAFARTNA, Base) if Base else (PAFARTNA,):
        for rho in args.rhos:
            cls(rho=rho, alpha=args.alpha).learn_many(warm)  # compile, or load the cache
    print(f"# {platform.processor() or platform.machine()}, {platform.python_version()}, "
          f"numpy {np.__version__}; points/s (higher is better), best of {args.repeat}")
    header = (f"{'stream':>6} {'points':>8} {'rho':>6} {'N':>7} {'cand/pt':>8} {'indexed':>11} "
              + (f"{'base':>10} {'idx/base':>8} " if Base else "")
              + f"{'full':>8} {'artlib':>7} {'idx/full':>8} {'idx/artlib':>10} {'=full':>5} "
              f"{'=artlib':>7}")
    print(header)
    print("-" * len(header))
    for stream, n in ((s, n) for s in args.streams for n in args.sizes):
        x = wall_stream(n, np.random.default_rng(1), noise=0.001 if stream == "clean" else 0.002)
        for rho in args.rhos:
            def learn(cls, rho=rho, x=x) -> PAFARTNA:
                net = cls(rho=rho, alpha=args.alpha)
                net.learn_many(x)
                return net

            timed = _rates([lambda learn=learn, cls=cls: learn(cls)
                            for cls in ((PAFARTNA, Base) if Base else (PAFARTNA,))],
                           n, args.repeat)
            fast, net = timed[0]
            same = True
            base_cols = ""
            if Base:
                base, base_net = timed[1]
                same = np.array_equal(base_net.weights, net.weights)
                base_cols = f"{base:10.0f} {fast / base:8.2f} "

            prefix = x[: args.full_limit]
            ref = PAFARTNA(rho=rho, alpha=args.alpha, index=False)
            [(full, _)] = _rates([lambda ref=ref, prefix=prefix: ref.learn_many(prefix)],
                                 len(prefix))
            same = same and np.array_equal(ref.weights, learn(PAFARTNA, x=prefix).weights)

            art = _artlib(x[: args.artlib_limit], rho, args.alpha)
            art_same = "-"
            if art is not None:
                art_same = "yes" if np.array_equal(
                    art[1], learn(PAFARTNA, x=x[: args.artlib_limit]).weights) else "no"
            art_rate = f"{art[0]:7.0f}" if art else f"{'-':>7}"
            art_ratio = f"{fast / art[0]:10.0f}" if art else f"{'-':>10}"
            print(f"{stream:>6} {n:8d} {rho:6.3f} {net.n_categories:7d} "
                  f"{net.candidates_examined / n:8.1f} {fast:11.0f} {base_cols}{full:8.0f} "
                  f"{art_rate} {fast / full:8.0f} {art_ratio} {'yes' if same else 'NO':>5} "
                  f"{art_same:>7}")
    print(f"# full search on the first {args.full_limit} points, artlib on the first "
          f"{args.artlib_limit}")


if __name__ == "__main__":
    main()
