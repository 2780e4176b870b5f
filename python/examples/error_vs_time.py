#!/usr/bin/env python3
"""Error against time of the three estimators on one material and direction pair, driven
from Python: for each estimator and number of paths per estimate s = 1, 2, 4, ..., `trials`
independent estimates of f(wi, wo) are made in one batch call on the calling thread, timed
(CPU time of the thread), and compared with a reference. The relative RMS error (over trials
and RGB channels) is plotted against the time per estimate, log-log, into a PNG; a table goes
to stdout. The approximate estimator is deterministic: one point, its error is its bias.

    python examples/error_vs_time.py [MATERIAL.json] [--wi 30,0] [--wo -40,20]
        [--trials 64] [--max-samples 1024] [--out error_vs_time.png] [--quick]

Reference: both unbiased estimators with many paths (on all cores), combined by inverse
variance; the script prints each, their difference in standard errors, and the reference's
own relative standard error (the floor of the curves).
"""

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import layered  # noqa: E402

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parents[1] / "materials" / "car_paint.json"


def direction(spec):
    """'theta,phi' in degrees to a unit vector."""
    t, p = (np.radians(float(x)) for x in spec.split(","))
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def reference(m, wi, wo, rows, samples):
    """Mean and standard error of f from `rows` estimates of `samples` paths each."""
    f = m.eval(wi, np.tile(wo, (rows, 1)), seed=12345, samples=samples).astype(np.float64)
    return f.mean(axis=0), f.std(axis=0, ddof=1) / np.sqrt(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("material", nargs="?", default=str(DEFAULT))
    ap.add_argument("--name", help="material of a library file")
    ap.add_argument("--wi", default="30,0", help="theta,phi in degrees")
    ap.add_argument("--wo", default="-40,20", help="theta,phi in degrees")
    ap.add_argument("--trials", type=int, default=64)
    ap.add_argument("--max-samples", type=int, default=1024)
    ap.add_argument("--ref-rows", type=int, default=256)
    ap.add_argument("--ref-samples", type=int, default=2048)
    ap.add_argument("--out", default="error_vs_time.png")
    ap.add_argument("--quick", action="store_true", help="small counts (a smoke run)")
    args = ap.parse_args()
    if args.quick:
        args.trials, args.max_samples, args.ref_rows, args.ref_samples = 16, 16, 64, 256
    base = layered.load(args.material, args.name)
    wi, wo = direction(args.wi), direction(args.wo)
    name = Path(args.material).stem + (f" / {args.name}" if args.name else "")

    refs = {}
    for est in ("unidirectional", "bidirectional"):
        try:
            refs[est] = reference(base.with_estimator(est), wi, wo, args.ref_rows,
                                  args.ref_samples)
        except layered.LayeredError as e:
            print(f"reference: {est} left out ({e.status_name})")
    w = {k: 1 / np.maximum(se, 1e-30) ** 2 for k, (_, se) in refs.items()}
    ref = sum(w[k] * refs[k][0] for k in refs) / sum(w.values())
    ref_se = 1 / np.sqrt(sum(w.values()))
    for k, (mean, se) in refs.items():
        print(f"reference {k:<15} {np.array2string(mean, precision=5)} "
              f"+- {np.array2string(se, precision=2)}")
    if len(refs) == 2:
        (a, sa), (b, sb) = refs.values()
        print(f"difference in standard errors: {np.array2string((a - b) / np.hypot(sa, sb), precision=2)}")
    print(f"reference {np.array2string(ref, precision=5)}, relative standard error "
          f"{np.array2string(ref_se / ref, precision=4)}")
    if not np.all(ref > 0):
        raise SystemExit("f is 0 in a channel here: choose other directions")

    counts = [1 << k for k in range(int(np.log2(args.max_samples)) + 1)]
    rows = np.tile(wo, (args.trials, 1))
    fig, ax = plt.subplots(figsize=(7, 4.8))
    print(f"{'estimator':<15} {'paths':>6} {'us/estimate':>12} {'rel. RMSE':>10}")
    for est, marker in (("unidirectional", "o"), ("bidirectional", "s"), ("random_walk", "D"),
                        ("approximate", "^")):
        m = base.with_estimator(est)
        times, errors = [], []
        for s in ([1] if est == "approximate" else counts):
            try:
                m.eval(wi, rows[:1], samples=s, threads=1)  # warm up
            except layered.LayeredError as e:
                print(f"{est}: left out ({e.status_name}: {e.message})")
                break
            t = time.thread_time()
            f = m.eval(wi, rows, seed=s, samples=s, threads=1)
            dt = (time.thread_time() - t) / args.trials
            err = np.sqrt(np.mean(((f - ref) / ref) ** 2))
            times.append(dt)
            errors.append(err)
            print(f"{est:<15} {s:>6} {dt * 1e6:>12.1f} {err:>10.4f}")
        if times:
            ax.loglog(times, errors, marker=marker, label=est)
    t0 = ax.get_xlim()
    floor = float(np.sqrt(np.mean((ref_se / ref) ** 2)))
    ax.axhline(floor, color="0.6", linestyle=":", label="reference's standard error")
    ax.set_xlim(t0)
    ax.set_xlabel("CPU time per estimate (s), one thread")
    ax.set_ylabel("relative RMS error of f")
    ax.set_title(f"{name}: wi ({args.wi}), wo ({args.wo}) deg; {args.trials} trials per point",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
