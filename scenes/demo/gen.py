#!/usr/bin/env python3
"""Generates the demo scene: scenes/demo/{demo.obj, demo.mtl, textures/*.png}.

A small room (wooden floor, plaster walls) lit by a window-like area light in the left wall, with
objects on the floor: a car-paint sphere, a red mug, a lacquered teapot-like shape, and in front
an anodised-titanium sphere (thin film) and two very rough coats with and without multiple
scattering. The
layered stacks live in materials.json (hand-written, not generated). Pure Python (no numpy), and
deterministic: running it again reproduces the committed files byte for byte.

    python3 scenes/demo/gen.py        # rewrites the files next to this script
"""
import math
import os
import random
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
TEX = os.path.join(HERE, "textures")


# ---------------------------------------------------------------------------------------------
# PNG writer (8-bit RGB) and height-field -> tangent-space normal map
# ---------------------------------------------------------------------------------------------

def write_png(path, w, h, pixels):
    """pixels: list of rows, each a list of (r, g, b) floats in [0, 1] (already encoded)."""
    raw = bytearray()
    for row in pixels:
        raw.append(0)
        for r, g, b in row:
            raw += bytes(max(0, min(255, int(round(c * 255.0)))) for c in (r, g, b))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(bytes(raw), 9))
    png += chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def normal_map(hf, w, h, strength):
    """Height field hf[row][col] (rows top to bottom, wrapping) -> encoded normal map rows.

    Tangent space: x along +u (columns), y along +v (v grows upwards, i.e. towards row 0)."""
    rows = []
    for y in range(h):
        row = []
        for x in range(w):
            dhdu = (hf[y][(x + 1) % w] - hf[y][(x - 1) % w]) * 0.5 * w
            dhdv = (hf[(y - 1) % h][x] - hf[(y + 1) % h][x]) * 0.5 * h
            nx, ny, nz = -dhdu * strength, -dhdv * strength, 1.0
            l = math.sqrt(nx * nx + ny * ny + nz * nz)
            row.append((0.5 + 0.5 * nx / l, 0.5 + 0.5 * ny / l, 0.5 + 0.5 * nz / l))
        rows.append(row)
    return rows


def smooth_noise_1d(n, rng, passes):
    a = [rng.random() for _ in range(n)]
    for _ in range(passes):
        a = [(a[i - 1] + 2 * a[i] + a[(i + 1) % n]) * 0.25 for i in range(n)]
    return a


def textures():
    os.makedirs(TEX, exist_ok=True)
    rng = random.Random(7)
    n = 128

    # Wood: planks along u, grain rings, seams between planks. Albedo (sRGB) and normal map.
    planks = 8
    plank_tone = [0.8 + 0.4 * rng.random() for _ in range(planks)]
    plank_off = [rng.random() * 10 for _ in range(planks)]
    grain_noise = smooth_noise_1d(n, rng, 3)
    alb, hf = [], []
    for y in range(n):
        arow, hrow = [], []
        for x in range(n):
            p = y * planks // n
            fy = (y * planks / n) % 1.0
            ring = math.sin((x / n * 2 * math.pi) * 3 + plank_off[p] + 6.0 * grain_noise[(y * 3) % n])
            ring = 0.5 + 0.5 * ring
            t = plank_tone[p] * (0.75 + 0.25 * ring ** 3)
            seam = 1.0 if (fy < 0.03 or fy > 0.97) else 0.0
            r, g, b = 0.78 * t, 0.5 * t, 0.28 * t
            if seam:
                r, g, b = r * 0.35, g * 0.35, b * 0.35
            arow.append((r, g, b))
            hrow.append(-0.02 * seam + 0.002 * ring)
        alb.append(arow)
        hf.append(hrow)
    write_png(os.path.join(TEX, "wood_albedo.png"), n, n, alb)
    write_png(os.path.join(TEX, "wood_normal.png"), n, n, normal_map(hf, n, n, 0.6))

    # Brushed metal: height varies across v only, so the grooves run along u (around the mug).
    lines = [rng.gauss(0.0, 1.0) for _ in range(n)]
    hf = [[0.0015 * lines[y] for _ in range(n)] for y in range(n)]
    write_png(os.path.join(TEX, "brushed_normal.png"), n, n, normal_map(hf, n, n, 1.0))

    # Hammered metal: overlapping spherical dents.
    hf = [[0.0] * n for _ in range(n)]
    for _ in range(60):
        cx, cy, rad = rng.random() * n, rng.random() * n, 6 + rng.random() * 8
        for y in range(int(cy - rad), int(cy + rad) + 1):
            for x in range(int(cx - rad), int(cx + rad) + 1):
                d2 = ((x - cx) ** 2 + (y - cy) ** 2) / (rad * rad)
                if d2 < 1.0:
                    hf[y % n][x % n] -= 0.02 * (1.0 - d2)
    write_png(os.path.join(TEX, "hammered_normal.png"), n, n, normal_map(hf, n, n, 0.5))

    # Scratches: thin random straight grooves.
    hf = [[0.0] * n for _ in range(n)]
    for _ in range(40):
        x0, y0 = rng.random() * n, rng.random() * n
        ang = rng.random() * math.pi
        length = 10 + rng.random() * 50
        for s in range(int(length * 2)):
            x = int(x0 + math.cos(ang) * s * 0.5) % n
            y = int(y0 + math.sin(ang) * s * 0.5) % n
            hf[y][x] = -0.01
    write_png(os.path.join(TEX, "scratch_normal.png"), n, n, normal_map(hf, n, n, 1.0))


# ---------------------------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------------------------

class Obj:
    def __init__(self):
        self.v, self.vt, self.vn, self.lines = [], [], [], []

    def add(self, name, material, verts, faces):
        """verts: list of (p, uv, n); faces: list of index triples/quads into verts."""
        base_v, base_t, base_n = len(self.v), len(self.vt), len(self.vn)
        for p, uv, nrm in verts:
            self.v.append(p)
            self.vt.append(uv)
            self.vn.append(nrm)
        self.lines.append("o %s" % name)
        self.lines.append("usemtl %s" % material)
        for f in faces:
            self.lines.append("f " + " ".join(
                "%d/%d/%d" % (base_v + i + 1, base_t + i + 1, base_n + i + 1) for i in f))

    def write(self, path, mtl):
        out = ["# liblayered demo scene, generated by gen.py", "mtllib %s" % mtl]
        out += ["v %.5f %.5f %.5f" % p for p in self.v]
        out += ["vt %.5f %.5f" % t for t in self.vt]
        out += ["vn %.4f %.4f %.4f" % n for n in self.vn]
        out += self.lines
        with open(path, "w") as f:
            f.write("\n".join(out) + "\n")


def norm(v):
    l = math.sqrt(sum(c * c for c in v))
    return tuple(c / l for c in v)


def quad(o, name, material, corner, eu, ev, n, uv_scale=(1.0, 1.0)):
    """A rectangle corner + s*eu + t*ev, facing n."""
    verts = []
    for s, t in ((0, 0), (1, 0), (1, 1), (0, 1)):
        p = tuple(corner[i] + s * eu[i] + t * ev[i] for i in range(3))
        verts.append((p, (s * uv_scale[0], t * uv_scale[1]), n))
    o.add(name, material, verts, [(0, 1, 2), (0, 2, 3)])


def lathe(o, name, material, pieces, centre, segments, v_scale=1.0):
    """Surface of revolution about the y axis through `centre`. pieces: list of profile polylines
    [(r, y), ...]; each piece gets its own vertices so edges between pieces stay crisp. The outward
    side of a piece lies to the right of its direction of travel in the (r, y) plane."""
    cx, cy, cz = centre
    verts, faces = [], []
    vacc = 0.0
    for piece in pieces:
        m = len(piece)
        seg_len = [math.dist(piece[i], piece[i + 1]) for i in range(m - 1)]
        vs = [vacc]
        for s in seg_len:
            vs.append(vs[-1] + s)
        vacc = vs[-1]
        prof_n = []
        for i in range(m):
            a = piece[max(i - 1, 0)]
            b = piece[min(i + 1, m - 1)]
            dr, dy = b[0] - a[0], b[1] - a[1]
            prof_n.append(norm((dy, -dr)))
        base = len(verts)
        for j in range(segments + 1):
            phi = 2 * math.pi * j / segments
            c, s = math.cos(phi), math.sin(phi)
            for i, (r, y) in enumerate(piece):
                nr, ny = prof_n[i]
                verts.append(((cx + r * c, cy + y, cz - r * s), (j / segments, vs[i] * v_scale),
                              (nr * c, ny, -nr * s)))
        for j in range(segments):
            for i in range(m - 1):
                a = base + j * m + i
                b = base + (j + 1) * m + i
                # (phi, y) orientation: with z = -r sin(phi), +phi turns counter-clockwise seen
                # from +y, so this winding faces outwards for a profile that rises at r > 0.
                if piece[i] == piece[i + 1]:
                    continue
                faces.append((a, b, b + 1))
                faces.append((a, b + 1, a + 1))
    o.add(name, material, verts, faces)


def tube(o, name, material, path, radii, segments):
    """A tube along a polyline `path` with per-point radii (a swept circle); open ends."""
    verts, faces = [], []
    m = len(path)
    up = (0.0, 1.0, 0.0)
    for i in range(m):
        a = path[max(i - 1, 0)]
        b = path[min(i + 1, m - 1)]
        t = norm(tuple(b[k] - a[k] for k in range(3)))
        ref = up if abs(sum(t[k] * up[k] for k in range(3))) < 0.9 else (1.0, 0.0, 0.0)
        n1 = norm((t[1] * ref[2] - t[2] * ref[1], t[2] * ref[0] - t[0] * ref[2],
                   t[0] * ref[1] - t[1] * ref[0]))
        n2 = (t[1] * n1[2] - t[2] * n1[1], t[2] * n1[0] - t[0] * n1[2], t[0] * n1[1] - t[1] * n1[0])
        for j in range(segments + 1):
            phi = 2 * math.pi * j / segments
            d = tuple(math.cos(phi) * n1[k] + math.sin(phi) * n2[k] for k in range(3))
            p = tuple(path[i][k] + radii[i] * d[k] for k in range(3))
            verts.append((p, (j / segments, i / (m - 1)), d))
    for i in range(m - 1):
        for j in range(segments):
            a = i * (segments + 1) + j
            b = a + segments + 1
            faces.append((a, a + 1, b + 1))
            faces.append((a, b + 1, b))
    o.add(name, material, verts, faces)


def sphere_profile(radius, steps):
    return [(radius * math.sin(math.pi * i / steps), -radius * math.cos(math.pi * i / steps))
            for i in range(steps + 1)]


def geometry():
    o = Obj()
    W, H, D = 2.0, 2.6, 2.6  # half-width (x), height (y), half-depth (z)
    # Floor (wood, texture repeated), ceiling, walls. Normals face into the room.
    quad(o, "floor", "floor_wood", (-W, 0, D), (2 * W, 0, 0), (0, 0, -2 * D), (0, 1, 0), (2, 2))
    quad(o, "ceiling", "ceiling", (-W, H, -D), (2 * W, 0, 0), (0, 0, 2 * D), (0, -1, 0))
    quad(o, "back_wall", "wall", (-W, 0, -D), (2 * W, 0, 0), (0, H, 0), (0, 0, 1))
    quad(o, "right_wall", "wall_tinted", (W, 0, -D), (0, 0, 2 * D), (0, H, 0), (-1, 0, 0))
    quad(o, "front_wall", "wall", (W, 0, D), (-2 * W, 0, 0), (0, H, 0), (0, 0, -1))
    # Left wall with a window opening: four panels around it, and the emitter a hair inside.
    wy0, wy1, wz0, wz1 = 0.9, 2.2, -1.2, 0.6
    quad(o, "left_wall_low", "wall", (-W, 0, D), (0, 0, -2 * D), (0, wy0, 0), (1, 0, 0))
    quad(o, "left_wall_high", "wall", (-W, wy1, D), (0, 0, -2 * D), (0, H - wy1, 0), (1, 0, 0))
    quad(o, "left_wall_front", "wall", (-W, wy0, D), (0, 0, wz1 - D), (0, wy1 - wy0, 0), (1, 0, 0))
    quad(o, "left_wall_back", "wall", (-W, wy0, wz0), (0, 0, -D - wz0), (0, wy1 - wy0, 0), (1, 0, 0))
    quad(o, "window", "window", (-W + 0.001, wy0, wz1), (0, 0, wz0 - wz1), (0, wy1 - wy0, 0),
         (1, 0, 0))

    # Car paint: a sphere.
    r = 0.42
    lathe(o, "car_paint_sphere", "car_paint", [sphere_profile(r, 16)], (-0.85, r, -0.35), 32)

    # Mug: outer wall, rim, inner wall, inner bottom, outer bottom; and a handle.
    R, Hm, t = 0.2, 0.42, 0.02
    mx, mz = 0.05, 0.55
    mug = [
        [(0.0, 0.0), (R - 0.02, 0.0)],
        [(R - 0.02, 0.0), (R, 0.02), (R, Hm)],
        [(R, Hm), (R - t, Hm)],
        [(R - t, Hm), (R - t, t + 0.02), (R - t - 0.02, t)],
        [(R - t - 0.02, t), (0.0, t)],
    ]
    lathe(o, "mug_body", "mug", mug, (mx, 0.0, mz), 32, v_scale=2.0)
    handle = []
    for i in range(13):
        a = -math.pi / 2 + math.pi * i / 12
        handle.append((mx + R - 0.01 + 0.13 * math.cos(a), 0.21 + 0.12 * math.sin(a), mz))
    tube(o, "mug_handle", "mug", handle, [0.028] * len(handle), 12)

    # Teapot-like shape: squashed body, lid knob, spout and handle, lacquered.
    tx, tz = 0.85, -0.45
    body = [(0.55 * math.sin(math.pi * i / 14) * (1.0 - 0.25 * (i / 14) ** 2),
             0.62 * (1 - math.cos(math.pi * i / 14)) / 2) for i in range(15)]
    body[0] = (0.0, 0.0)
    body[-1] = (0.0, body[-1][1])
    lathe(o, "teapot_body", "teapot", [body], (tx, 0.0, tz), 32)
    knob = [(0.0, 0.0), (0.05, 0.0), (0.06, 0.03), (0.03, 0.07), (0.0, 0.08)]
    lathe(o, "teapot_knob", "teapot", [knob], (tx, 0.6, tz), 16)
    spout = []
    for i in range(9):
        s = i / 8
        spout.append((tx - 0.42 - 0.3 * s, 0.22 + 0.3 * s * s + 0.12 * s, tz))
    tube(o, "teapot_spout", "teapot", spout, [0.08 - 0.045 * i / 8 for i in range(9)], 12)
    th = []
    for i in range(13):
        a = -math.pi / 2 + math.pi * i / 12
        th.append((tx + 0.48 + 0.16 * math.cos(a), 0.32 + 0.15 * math.sin(a), tz))
    tube(o, "teapot_handle", "teapot", th, [0.03] * len(th), 10)

    # Front row: anodised titanium (a thin film on a metal: interference colours), and two
    # spheres with the same very rough coat over a blue base, with and without multiple
    # scattering on the coat's microsurface (the energy a single-scattering coat loses).
    rs = 0.2
    lathe(o, "anodised_sphere", "anodised_titanium", [sphere_profile(rs, 12)],
          (-0.5, rs, 1.05), 24)
    lathe(o, "rough_coat_ms_sphere", "rough_coat", [sphere_profile(rs, 12)], (0.4, rs, 1.1), 24)
    lathe(o, "rough_coat_ss_sphere", "rough_coat_single", [sphere_profile(rs, 12)],
          (0.85, rs, 1.05), 24)

    o.write(os.path.join(HERE, "demo.obj"), "demo.mtl")


MTL = """# liblayered demo scene materials. Kd/map_Kd/norm are the Lambertian fallback (and what
# --lambert previews); the layered stacks of the names listed in materials.json replace them.
newmtl floor_wood
Kd 0.45 0.28 0.15
map_Kd textures/wood_albedo.png
norm textures/wood_normal.png

newmtl ceiling
Kd 0.8 0.8 0.8

newmtl wall
Kd 0.75 0.72 0.68

newmtl wall_tinted
Kd 0.35 0.5 0.65

newmtl window
Kd 0 0 0
Ke 14 13 11.5

newmtl car_paint
Kd 0.15 0.25 0.6

newmtl mug
Kd 0.7 0.08 0.06
norm textures/brushed_normal.png

newmtl teapot
Kd 0.6 0.35 0.1
norm textures/hammered_normal.png

newmtl anodised_titanium
Kd 0.45 0.3 0.6

newmtl rough_coat
Kd 0.15 0.35 0.75

newmtl rough_coat_single
Kd 0.15 0.35 0.75
"""


def main():
    textures()
    geometry()
    with open(os.path.join(HERE, "demo.mtl"), "w") as f:
        f.write(MTL)


if __name__ == "__main__":
    main()
