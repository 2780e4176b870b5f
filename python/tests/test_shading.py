"""Material.eval / pdf / sample / albedo: shapes, agreement with the library's single calls
row by row (bit for bit), independence of the thread count, and two statistical checks of
the values through the Python path (eval against sample, pdf normalisation)."""

import pickle

import numpy as np
import pytest

import layered
from conftest import coated_diffuse, hemisphere


def test_the_installed_package_is_tested():
    # Not the source folder: the package pip installed, with its library inside.
    assert "site-packages" in layered.__file__
    minor = tuple(int(x) for x in layered.__version__.split(".")[:2])
    assert layered.LIB_PATH.exists() and layered.library_version()[:2] == minor


def test_shapes_and_broadcasting(materials):
    m = materials["coated_diffuse"]
    wo = hemisphere(7)
    f = m.eval([0, 0, 1], wo)
    assert f.shape == (7, 3) and f.dtype == np.float32
    assert m.eval([0, 0.2, 1], [0.3, 0, 1]).shape == (1, 3)
    assert m.eval(wo, [0, 0, 1]).shape == (7, 3)
    assert m.pdf(wo, wo).shape == (7,)
    s = m.sample(wo)
    assert s.wo.shape == (7, 3) and s.weight.shape == (7, 3)
    assert s.pdf.shape == (7,) and s.flags.shape == (7,) and s.flags.dtype == np.uint32
    wo_, weight, pdf, flags = s
    assert wo_ is s.wo
    assert m.albedo([[0, 0, 1], [0.5, 0, 1]], samples=100).shape == (2, 3)
    assert m.eval(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0, 3)
    # Float64, integer, list, read-only and strided input are all accepted.
    assert np.array_equal(m.eval(np.array([0.0, 0.0, 1.0]), wo), m.eval([0, 0, 1], wo))
    ro = np.array(wo, np.float32)
    ro.setflags(write=False)
    assert np.array_equal(m.eval([0, 0, 1], ro), m.eval([0, 0, 1], wo))
    assert np.array_equal(m.eval([0, 0, 1], np.asfortranarray(wo)), m.eval([0, 0, 1], wo))
    assert np.array_equal(m.pdf(wo[::2], wo[::2]), m.pdf(wo, wo)[::2])
    with pytest.raises(ValueError):
        m.eval([0, 1], wo)
    with pytest.raises(ValueError):
        m.eval(hemisphere(3), hemisphere(4))
    with pytest.raises(ValueError):
        m.eval(np.zeros((2, 3, 3)), wo)


def test_rows_equal_single_calls(materials, single):
    wi, wo = hemisphere(60, 1), hemisphere(60, 2)
    wi[::5, 2] *= -1  # some from below
    for name, m in materials.items():
        f = m.eval(wi, wo, seed=42, samples=3, threads=1)
        pdf = m.pdf(wi, wo, threads=1)
        s = m.sample(wi, seed=42, threads=1)
        for i in range(len(wi)):
            seed = layered.batch_seed(42, i)
            st, fi = single.eval(m, wi[i], wo[i], seed, 3)
            assert st == 0 and np.array_equal(fi.view(np.uint32), f[i].view(np.uint32)), name
            st, si = single.sample(m, wi[i], seed)
            assert st == 0 and np.array_equal(si["wo"], s.wo[i]), name
            assert np.array_equal(si["weight"], s.weight[i]) and si["flags"] == s.flags[i]
            assert si["pdf"] == s.pdf[i]
            st, pi = single.pdf(m, wi[i], wo[i])
            assert st == 0 and pi == pdf[i], name


def test_threads_do_not_change_results(materials):
    wi, wo = hemisphere(3000, 3), hemisphere(3000, 4)
    for m in materials.values():
        ref = (m.eval(wi, wo, seed=9, threads=1), m.sample(wi, seed=9, threads=1),
               m.pdf(wi, wo, threads=1))
        for t in (0, 2, 5):
            assert np.array_equal(m.eval(wi, wo, seed=9, threads=t), ref[0])
            s = m.sample(wi, seed=9, threads=t)
            for a, b in zip(s, ref[1]):
                assert np.array_equal(a, b)
            assert np.array_equal(m.pdf(wi, wo, threads=t), ref[2])


def test_seeds(materials):
    m = materials["car_paint"]
    wi, wo = [0, 0.3, 1], np.tile([0.2, 0.1, 1.0], (256, 1))
    a, b = m.eval(wi, wo, seed=0), m.eval(wi, wo, seed=1)
    assert np.array_equal(a, m.eval(wi, wo, seed=0))
    # Different seeds: different rows, and not the same rows shifted.
    assert not np.array_equal(a, b) and not np.array_equal(a[1:], b[:-1])
    assert len({tuple(r) for r in a}) > 128


def test_eval_agrees_with_sample():
    # Directional albedo two ways: the mean sample weight, and f * pi over cosine-distributed
    # wo (one eval path each). 400k rows each give a standard error of about 0.19% of the
    # albedo, so a 1% disagreement shows at about 5 sigma.
    m = coated_diffuse(alpha=0.3, albedo=0.8)
    wi = np.array([0.4, 0.1, 0.9])
    n = 400_000
    a_s, se_s = m.albedo(wi, samples=n, seed=5, return_stderr=True)
    wo = hemisphere(n, 6, cosine=True)
    f = m.eval(wi, wo, seed=7).astype(np.float64) * np.pi
    a_e, se_e = f.mean(axis=0), f.std(axis=0, ddof=1) / np.sqrt(n)
    sigma = np.sqrt(se_s[0] ** 2 + se_e ** 2)
    assert np.all(sigma < 0.0021 * a_e), (sigma, a_e)
    assert np.all(np.abs(a_s[0] - a_e) < 5 * sigma), (a_s, a_e, sigma)


def sphere_and_cone(rng, n, axis, half_angle, share=0.25):
    """n directions, uniform on the sphere and, a `share` of them, uniform in a cone of
    `half_angle` around the unit `axis`, with their mixture's density (per steradian)."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    k = int(n * share)
    cos_max = np.cos(half_angle)
    c = 1 - rng.random(k) * (1 - cos_max)
    phi = 2 * np.pi * rng.random(k)
    r = np.sqrt(np.maximum(0, 1 - c * c))
    local = np.stack([r * np.cos(phi), r * np.sin(phi), c], axis=1)
    t = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    t /= np.linalg.norm(t)
    b = np.cross(axis, t)
    d[:k] = local @ np.stack([t, b, axis])
    in_cone = d @ axis >= cos_max
    density = (1 - share) / (4 * np.pi) + share * in_cone / (2 * np.pi * (1 - cos_max))
    return d, density


def test_pdf_is_normalised(materials):
    # Over the whole sphere, three quarters of the directions uniform and a quarter in a cone
    # around the mirror direction (car paint's coat is a narrow peak, alpha 0.01, weighted by how often
    # the sampler reflects there): 800k give a standard error of 0.1-0.2%.
    n = 800_000
    rng = np.random.default_rng(11)
    wi = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    w, density = sphere_and_cone(rng, n, wi * [-1, -1, 1], 0.1)
    for name in ("coated_diffuse", "car_paint"):
        m = materials[name]
        p = m.pdf(wi, w).astype(np.float64) / density
        mean, se = p.mean(), p.std(ddof=1) / np.sqrt(n)
        assert se < 0.0022 and abs(mean - 1) < 5 * se, (name, mean, se)


def test_sample_flags():
    smooth = layered.Material.from_dict({"layers": [
        {"interface": "dielectric", "ior": 1.5, "alpha": 0},
        {"interface": "diffuse", "albedo": 0.5}]})
    s = smooth.sample(np.tile([0.3, 0, 1.0], (4000, 1)), seed=1)
    delta = (s.flags & layered.SAMPLE_DELTA) != 0
    assert 0 < delta.sum() < 4000
    assert np.all(s.pdf[delta] == 0) and np.all(s.pdf[~delta & (s.flags != 0)] > 0)
    assert np.all((s.flags & layered.SAMPLE_TRANSMISSION) == 0)  # opaque
    hit = s.flags != 0
    assert np.all(s.wo[hit, 2] > 0)
    # The mirror direction of the smooth coat.
    mirror = s.wo[delta] / np.linalg.norm(s.wo[delta], axis=1, keepdims=True)
    w = np.array([0.3, 0, 1.0]) / np.hypot(0.3, 1.0)
    assert np.allclose(mirror, [-w[0], -w[1], w[2]], atol=1e-5)


def test_estimator_property_and_copies(materials):
    m = materials["coated_conductor"]
    assert m.estimator == "unidirectional" and m.num_layers == 2
    b = m.with_estimator("bidirectional")
    assert b.estimator == "bidirectional" and m.estimator == "unidirectional"
    wo = hemisphere(50, 8)
    assert not np.array_equal(m.eval([0, 0, 1], wo), b.eval([0, 0, 1], wo))
    approx = m.with_estimator("approximate")
    assert np.array_equal(approx.eval([0, 0, 1], wo, seed=1), approx.eval([0, 0, 1], wo, seed=2))
    with pytest.raises(ValueError):
        m.estimator = "fast"
    again = pickle.loads(pickle.dumps(b))
    assert again.estimator == "bidirectional"
    assert np.array_equal(again.eval([0, 0, 1], wo), b.eval([0, 0, 1], wo))


def test_library_file(tmp_path):
    doc = """{"materials": {
        "red": {"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.1},
                           {"interface": "diffuse", "albedo": [0.8, 0.1, 0.1]}]},
        "gold": {"layers": [{"interface": "conductor", "eta": [0.18, 0.42, 1.37],
                             "k": [3.42, 2.35, 1.77], "alpha": 0.2}]}}}"""
    p = tmp_path / "lib.json"
    p.write_text(doc)
    assert sorted(layered.material_names(p)) == ["gold", "red"]
    red = layered.load(p, "red")
    f = red.eval([0, 0, 1], [0.5, 0, 1], samples=4000)
    assert f[0, 0] > 3 * f[0, 1]
    assert layered.load(p, name="gold").num_layers == 1


def test_texture_list(tmp_path):
    p = tmp_path / "lib.json"
    p.write_text('{"textures": ["wood.png", "maps/n.png"], "materials": {}}')
    assert layered.textures(p) == ["wood.png", "maps/n.png"]
    assert layered.textures(b'{"materials": {}}') == []
    with pytest.raises(layered.LayeredError) as e:
        layered.textures(b'{"textures": [1], "materials": {}}')
    assert "must be a string" in str(e.value)


def test_fork_after_threads():
    # A child forked after the parent used the worker threads must not wait on the parent's
    # threads, which do not exist in it.
    import multiprocessing as mp
    m = coated_diffuse()
    wo = hemisphere(5000, 1)
    ref = m.eval([0, 0, 1], wo, threads=0)
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        r = pool.apply_async(_eval_in_child, (m, wo))
        got = r.get(timeout=60)
    assert np.array_equal(got, ref)


def _eval_in_child(m, wo):
    return m.eval([0, 0, 1], wo, threads=0)
