import ctypes as C
from pathlib import Path

import numpy as np
import pytest

import layered
from layered import _lib

REPO = Path(__file__).resolve().parents[2]
MATERIALS = REPO / "materials"


@pytest.fixture
def materials():
    return {p.stem: layered.load(p) for p in sorted(MATERIALS.glob("*.json"))}


def coated_diffuse(alpha=0.3, albedo=0.8, estimator="unidirectional"):
    return layered.Material.from_dict({
        "estimator": estimator,
        "layers": [{"interface": "dielectric", "ior": 1.5, "alpha": alpha},
                   {"interface": "diffuse", "albedo": albedo}],
    })


def hemisphere(n, seed=0, cosine=False):
    """n directions of the upper hemisphere: uniform, or cosine-distributed."""
    rng = np.random.default_rng(seed)
    u, v = rng.random(n), rng.random(n)
    z = np.sqrt(u) if cosine else u
    r = np.sqrt(np.maximum(1 - z * z, 0))
    phi = 2 * np.pi * v
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


class Single:
    """The library's single calls, for row-by-row comparison with the batch calls."""

    def __init__(self):
        lib = _lib.lib
        p, u32, u64 = C.c_void_p, C.c_uint32, C.c_uint64
        lib.layered_eval_ex.argtypes = [p, p, p, p, u64, u32, p, p]
        lib.layered_eval_ex.restype = u32
        lib.layered_sample.argtypes = [p, p, p, u64, p]
        lib.layered_sample.restype = u32
        lib.layered_pdf.argtypes = [p, p, p, p, u64, p]
        lib.layered_pdf.restype = u32
        self.lib = lib

    def eval(self, m, wi, wo, seed, samples):
        wi, wo = (np.ascontiguousarray(x, np.float32) for x in (wi, wo))
        f = np.zeros(3, np.float32)
        st = self.lib.layered_eval_ex(m._ptr, None, wi.ctypes.data, wo.ctypes.data, seed,
                                      samples, f.ctypes.data, None)
        return st, f

    def sample(self, m, wi, seed):
        wi = np.ascontiguousarray(wi, np.float32)
        out = np.zeros(1, _lib.SAMPLE_DTYPE)
        st = self.lib.layered_sample(m._ptr, None, wi.ctypes.data, seed, out.ctypes.data)
        return st, out[0]

    def pdf(self, m, wi, wo):
        wi, wo = (np.ascontiguousarray(x, np.float32) for x in (wi, wo))
        p = np.zeros(1, np.float32)
        st = self.lib.layered_pdf(m._ptr, None, wi.ctypes.data, wo.ctypes.data, 0, p.ctypes.data)
        return st, p[0]


@pytest.fixture(scope="session")
def single():
    return Single()
