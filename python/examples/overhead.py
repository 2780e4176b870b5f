#!/usr/bin/env python3
"""What the Python layer costs per row: `Material.eval`, `sample` and `pdf` on one thread,
against the library's own time per row (the same batch call made straight through ctypes on
ready arrays, so that nothing of Python is left in it but one call per 20000 rows: the
same N rows repeated), for several batch sizes N. The ratio is Python's time per row over the library's: the fixed cost
of a call (argument checks, conversions, output arrays) is spread over its N rows.

    python examples/overhead.py [--material PATH] [--quick] [--max-ratio 3 --at 256]

With --max-ratio R the script exits non-zero when a ratio at N >= --at exceeds R.
Times are the best of several repetitions of the calling thread's CPU time (threads=1: the
library works on the calling thread), so that other load on the machine does not count.
"""

import argparse
import ctypes as C
import sys
import time
from pathlib import Path

import numpy as np

import layered
from layered import _lib

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parents[1] / "materials" / "coated_diffuse.json"


def best(f, reps):
    f()
    out = float("inf")
    for _ in range(reps):
        t = time.thread_time()
        f()
        out = min(out, time.thread_time() - t)
    return out


def library_per_row(m, op, wi, wo, reps):
    """Seconds per row of the raw batch call on `len(wi)` rows."""
    n = len(wi)
    f, smp, p = np.empty((n, 3), np.float32), np.empty(n, _lib.SAMPLE_DTYPE), np.empty(n, np.float32)
    a, b = wi.ctypes.data, wo.ctypes.data
    lib = _lib.lib
    calls = {
        "eval": lambda: lib.layered_eval_batch(m._ptr, n, None, a, b, 0, 1, 1, f.ctypes.data,
                                               None, None, None),
        "sample": lambda: lib.layered_sample_batch(m._ptr, n, None, a, 0, 1, smp.ctypes.data,
                                                   None, None),
        "pdf": lambda: lib.layered_pdf_batch(m._ptr, n, None, a, b, 0, 1, p.ctypes.data, None,
                                             None),
    }
    assert calls[op]() == 0
    return best(calls[op], reps) / n


def python_per_row(m, op, wi, wo, reps, k):
    """Seconds per row of `k` calls of the Material method on the same `len(wi)` rows."""
    n = len(wi)
    calls = {
        "eval": lambda: m.eval(wi, wo, threads=1),
        "sample": lambda: m.sample(wi, threads=1),
        "pdf": lambda: m.pdf(wi, wo, threads=1),
    }
    f = calls[op]

    def run():
        for _ in range(k):
            f()
    return best(run, reps) / (n * k)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--material", default=str(DEFAULT))
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--max-ratio", type=float, help="fail when a ratio at N >= --at exceeds it")
    ap.add_argument("--at", type=int, default=256)
    args = ap.parse_args()
    m = layered.load(args.material)
    rng = np.random.default_rng(0)

    def dirs(n):
        d = rng.normal(size=(n, 3))
        d[:, 2] = np.abs(d[:, 2]) + 0.1
        return np.ascontiguousarray(d, np.float32)

    reps = 3 if args.quick else 7
    sizes = (1, 16, 256, 4096) if args.quick else (1, 16, 256, 4096, 65536)
    print(f"{Path(args.material).name}, threads=1, best of {reps}; CPU ns per row: the library's "
          "(same rows, repeated to 20000 at least), then Python's and the ratio")
    print(f"{'call':<7} " + " ".join(f"{'N=' + str(n):>20}" for n in sizes))
    worst = 0.0
    inputs = {n: (dirs(n), dirs(n)) for n in sizes}
    for op in ("eval", "sample", "pdf"):
        cells = []
        for n in sizes:
            wi, wo = inputs[n]
            # Both sides time about 20000 rows per repetition.
            k = -(-20000 // n)
            lib_ns = library_per_row(m, op, np.tile(wi, (k, 1)), np.tile(wo, (k, 1)),
                                     reps) * 1e9
            py_ns = python_per_row(m, op, wi, wo, reps, k) * 1e9
            ratio = py_ns / lib_ns
            if n >= args.at:
                worst = max(worst, ratio)
            cells.append(f"{lib_ns:6.0f} {py_ns:6.0f} {ratio:5.2f}x")
        print(f"{op:<7} " + " ".join(cells))
    print(f"worst ratio at N >= {args.at}: {worst:.2f}x (Python per row / library per row)")
    if args.max_ratio is not None and worst > args.max_ratio:
        print(f"FAIL: above {args.max_ratio}x", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
