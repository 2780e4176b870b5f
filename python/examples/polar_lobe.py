#!/usr/bin/env python3
"""Polar plot of a material's lobe: f(wi, wo) (luminance, without the cosine) over the
outgoing angle in the plane of incidence, once per estimator, with a band of one standard
error for the Monte Carlo ones. Written to a PNG.

    python examples/polar_lobe.py [MATERIAL.json] [--theta-i 30] [--samples 2048]
                                  [--points 181] [--log] [--out lobe.png] [--quick]

The light comes from +theta_i (wi = (sin, 0, cos)); a mirror-like lobe peaks at -theta_i.
Light the stack transmits is drawn in the lower half. An estimator that cannot evaluate the
material (the bidirectional one refuses exact smooth interfaces) is left out, with its reason.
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
DEFAULT = HERE.parents[1] / "materials" / "coated_conductor.json"
ESTIMATORS = ("unidirectional", "bidirectional", "random_walk", "approximate")
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def plane(theta):
    """Directions of the plane of incidence (xz) at polar angles theta (radians from +z)."""
    return np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("material", nargs="?", default=str(DEFAULT))
    ap.add_argument("--name", help="material of a library file")
    ap.add_argument("--theta-i", type=float, default=30.0, help="incidence, degrees")
    ap.add_argument("--samples", type=int, default=2048, help="paths per direction")
    ap.add_argument("--points", type=int, default=181, help="outgoing directions per half")
    ap.add_argument("--log", action="store_true", help="logarithmic radius")
    ap.add_argument("--out", default="lobe.png")
    ap.add_argument("--quick", action="store_true", help="few samples and points (a smoke run)")
    args = ap.parse_args()
    if args.quick:
        args.samples, args.points = 64, 37
    base = layered.load(args.material, args.name)
    ti = np.radians(args.theta_i)
    wi = np.array([np.sin(ti), 0.0, np.cos(ti)])
    # Grazing ends are left out: f is 0 at exactly 90 degrees.
    up = np.radians(np.linspace(-89, 89, args.points))
    lower = np.pi + up
    transmits = base.with_estimator("approximate").eval(wi, plane(lower)).any()
    theta = np.concatenate([up, lower]) if transmits else up

    fig, ax = plt.subplots(figsize=(7, 6 if transmits else 4.6),
                           subplot_kw={"projection": "polar"})
    ax.set_theta_zero_location("N")
    if not transmits:
        ax.set_thetamin(-90)
        ax.set_thetamax(90)
    styles = {"unidirectional": "-", "bidirectional": "--", "random_walk": "-.", "approximate": ":"}
    for est in ESTIMATORS:
        m = base.with_estimator(est)
        t = time.perf_counter()
        try:
            f, se = m.eval(wi, plane(theta), seed=1, samples=args.samples, return_stderr=True)
        except layered.LayeredError as e:
            print(f"{est}: left out ({e.status_name}: {e.message})")
            continue
        ms = (time.perf_counter() - t) * 1e3
        y, ye = f.astype(np.float64) @ LUMINANCE, se.astype(np.float64) @ LUMINANCE
        order = np.argsort(theta)
        (line,) = ax.plot(theta[order], y[order], styles[est], linewidth=1.5,
                          label=f"{est} ({ms:.0f} ms)")
        if ye.any():
            ax.fill_between(theta[order], (y - ye)[order].clip(0), (y + ye)[order],
                            color=line.get_color(), alpha=0.25, linewidth=0)
        print(f"{est}: peak f = {y.max():.4g} at {np.degrees(theta[np.argmax(y)]):.1f} deg, "
              f"{ms:.0f} ms for {len(theta)} directions x {args.samples} paths")
    if args.log:
        ax.set_rscale("symlog", linthresh=1e-3)
    # The light's direction: +theta_i is drawn to the left (angles grow counter-clockwise).
    r = ax.get_rmax()
    ax.annotate("", xy=(ti, 0), xytext=(ti, 0.9 * r),
                arrowprops=dict(arrowstyle="->", color="0.3"))
    ax.text(ti + 0.06, 0.8 * r, "wi", color="0.3", fontsize=9)
    name = Path(args.material).stem + (f" / {args.name}" if args.name else "")
    ax.set_title(f"{name}: f (luminance) for wi at {args.theta_i:g} deg, "
                 f"{args.samples} paths per direction", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(-0.12, 1.0) if not transmits else None,
              fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110, bbox_inches="tight")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
