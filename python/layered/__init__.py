"""layered: layered BSDFs (liblayered) over numpy arrays.

    import layered
    m = layered.load("materials/car_paint.json")
    f = m.eval([0, 0, 1], wo)              # (N, 3) f without the cosine, wo of shape (N, 3)
    wo, weight, pdf, flags = m.sample(wi, seed=1)

See `Material` for the conventions and `LayeredError` for failures."""

from ._lib import (LIB_PATH, SAMPLE_CAP_HIT, SAMPLE_DELTA, SAMPLE_REFLECTION,
                   SAMPLE_TRANSMISSION, lib as _clib)
from .errors import LayeredError
from .material import Material, Samples, load, material_names, textures

__version__ = "0.4.9"

__all__ = ["Material", "Samples", "LayeredError", "load", "material_names", "textures",
           "batch_seed", "library_version", "LIB_PATH", "SAMPLE_REFLECTION", "SAMPLE_TRANSMISSION",
           "SAMPLE_DELTA", "SAMPLE_CAP_HIT"]


def batch_seed(seed, row):
    """The seed of row ``row`` of a call made with ``seed`` (`layered_batch_seed`)."""
    return _clib.layered_batch_seed(seed, row)


def library_version():
    """The C library's version as (major, minor, patch)."""
    v = _clib.layered_version()
    return (v >> 16, (v >> 8) & 0xFF, v & 0xFF)
