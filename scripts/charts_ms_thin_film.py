#!/usr/bin/env python3
"""Charts of the multiple-scattering albedo and the thin film, drawn from the `layered` command-line tool (no plotting library):

* docs/charts/ms_albedo.svg: directional albedo (30 degrees) of a rough clear coat over a white
  Lambertian base against the coat's roughness, with and without multiple scattering;
* docs/charts/thin_film_rgb.svg: RGB reflectance at normal incidence of a film (IOR 1.33) on
  glass against the film's thickness (the colour convention of src/thin_film.rs).

    python3 scripts/charts_ms_thin_film.py [path/to/layered]   # default: target/release/layered
"""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "release", "layered")
OUT = os.path.join(ROOT, "docs", "charts")


def albedo(material, wi, samples):
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(material, f)
        path = f.name
    try:
        out = subprocess.run([BIN, "albedo", path, "--wi", wi, "--samples", str(samples), "--json"],
                             check=True, capture_output=True, text=True).stdout
    finally:
        os.unlink(path)
    return json.loads(out)


def svg(path, title, xlabel, ylabel, xs, series, ymax):
    """series: list of (label, colour, ys)."""
    w, h, l, r, t, b = 640, 400, 60, 20, 40, 50
    def px(x):
        return l + (x - xs[0]) / (xs[-1] - xs[0]) * (w - l - r)
    def py(y):
        return h - b - y / ymax * (h - t - b)
    e = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" '
         'font-size="12">' % (w, h), '<rect width="100%" height="100%" fill="white"/>',
         '<text x="%d" y="22" font-size="14">%s</text>' % (l, title)]
    for i in range(6):
        y = ymax * i / 5
        e.append('<line x1="%d" x2="%d" y1="%.1f" y2="%.1f" stroke="#ddd"/>' % (l, w - r, py(y), py(y)))
        e.append('<text x="%d" y="%.1f" text-anchor="end">%.2f</text>' % (l - 5, py(y) + 4, y))
    for i in range(6):
        x = xs[0] + (xs[-1] - xs[0]) * i / 5
        e.append('<text x="%.1f" y="%d" text-anchor="middle">%g</text>' % (px(x), h - b + 16, round(x, 3)))
    e.append('<text x="%d" y="%d" text-anchor="middle">%s</text>' % ((l + w - r) / 2, h - 12, xlabel))
    e.append('<text x="14" y="%d" transform="rotate(-90 14 %d)" text-anchor="middle">%s</text>'
             % (h / 2, h / 2, ylabel))
    for k, (label, colour, ys) in enumerate(series):
        pts = " ".join("%.1f,%.1f" % (px(x), py(y)) for x, y in zip(xs, ys))
        e.append('<polyline fill="none" stroke="%s" stroke-width="2" points="%s"/>' % (colour, pts))
        e.append('<text x="%d" y="%d" fill="%s">%s</text>' % (l + 10, t + 16 + 16 * k, colour, label))
    e.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(e) + "\n")


def main():
    os.makedirs(OUT, exist_ok=True)
    alphas = [0.05 * i for i in range(1, 21)]
    with_ms, without = [], []
    for a in alphas:
        for ms, dest in [(True, with_ms), (False, without)]:
            m = {"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": a, "multiple_scattering": ms},
                            {"interface": "diffuse", "albedo": 1.0}]}
            dest.append(albedo(m, "0.5,0,0.866", 20000)["albedo"][1])
    svg(os.path.join(OUT, "ms_albedo.svg"),
        "Rough coat (IOR 1.5) over a white Lambertian, albedo at 30 degrees",
        "coat roughness alpha", "albedo", alphas,
        [("multiple scattering", "#1f77b4", with_ms), ("single scattering", "#d62728", without)], 1.05)
    ds = [10.0 * i for i in range(0, 101)]
    rgb = [[], [], []]
    for d in ds:
        m = {"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0,
                         "thin_film": {"thickness_nm": d, "ior": 1.33}}]}
        a = albedo(m, "0,0,1", 20000)["reflect"]
        for c in range(3):
            rgb[c].append(a[c])
    svg(os.path.join(OUT, "thin_film_rgb.svg"),
        "Film of IOR 1.33 on glass (IOR 1.5): reflectance at normal incidence (linear sRGB)",
        "film thickness (nm)", "reflectance", ds,
        [("R", "#d62728", rgb[0]), ("G", "#2ca02c", rgb[1]), ("B", "#1f77b4", rgb[2])], 0.16)
    print("wrote", OUT)


if __name__ == "__main__":
    main()
