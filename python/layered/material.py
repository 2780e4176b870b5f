"""`Material`: one layered material held as the library's C descriptor, shaded over numpy
arrays of directions through the batch calls (every row on the library's worker threads)."""

import ctypes as C
import json
from typing import NamedTuple

import numpy as np

from . import _lib
from ._lib import lib
from .errors import LayeredError

_U32, _U64 = (1 << 32) - 1, (1 << 64) - 1
# Offsets of the descriptor's leading fields (struct_size, num_layers, exterior_ior,
# estimator, flags): the rest of it stays opaque.
_NUM_LAYERS, _ESTIMATOR, _FLAGS = 4, 12, 16
# Rows per call of `albedo` (bounds its memory; fixed, so results do not depend on it).
_ALBEDO_CHUNK = 1 << 16


class Samples(NamedTuple):
    """Result of `Material.sample`: ``wo`` (N, 3), ``weight`` (N, 3) = f |cos| / p, ``pdf``
    (N,), ``flags`` (N,) with the LAYERED_SAMPLE_* bits (0: the walk was absorbed)."""
    wo: np.ndarray
    weight: np.ndarray
    pdf: np.ndarray
    flags: np.ndarray


def _int(v, hi, what):
    v = int(v)
    if not 0 <= v <= hi:
        raise ValueError(f"{what} must be in [0, {hi}], not {v}")
    return v


def _addr(a):
    """Address of a C-contiguous array's data (from_buffer is cheaper than `a.ctypes.data`,
    which matters for small calls; read-only and empty arrays take the general way)."""
    try:
        return C.addressof(C.c_char.from_buffer(a))
    except (TypeError, ValueError):
        return a.ctypes.data


def _dirs(x, what):
    a = np.asarray(x, dtype=np.float32)
    if a.shape == (3,):
        return a.reshape(1, 3)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{what} must have shape (3,) or (N, 3), not {a.shape}")
    return a


def _pair(wi, wo):
    a, b = _dirs(wi, "wi"), _dirs(wo, "wo")
    if len(a) != len(b):
        if len(a) == 1:
            a = np.broadcast_to(a, b.shape)
        elif len(b) == 1:
            b = np.broadcast_to(b, a.shape)
        else:
            raise ValueError(f"wi has {len(a)} rows and wo {len(b)}: they must match, or one "
                             "must be a single direction")
    return np.ascontiguousarray(a), np.ascontiguousarray(b)


def _check(status, err, rows=None):
    """Raises the LayeredError of a failed call. A batch call that failed in some rows has
    written their statuses into ``rows`` (zeros before the call): the lowest is named."""
    if status:
        bad = np.flatnonzero(rows) if rows is not None else ()
        raise LayeredError.from_c(status, err, row=int(bad[0]) if len(bad) else None)


class Material:
    """A layered material. Make one with `layered.load`, `Material.from_json` or
    `Material.from_dict`; shade it with `eval`, `pdf`, `sample` and `albedo`.

    Directions are in the local shading frame (z = normal), ``wi`` towards the light and
    ``wo`` towards the viewer, of shape (3,) or (N, 3), and need not be normalised; a single
    direction is used for every row of the other argument. Results are float32 arrays with
    one row per direction. Row i of a call with ``seed`` is the library's single call with
    seed ``layered_batch_seed(seed, i)``: the same whatever ``threads`` is (0: every core,
    1: the calling thread only). Failures raise `LayeredError`."""

    __slots__ = ("_buf", "_ptr")

    def __init__(self):
        self._buf = (C.c_uint64 * ((_lib.MATERIAL_SIZE + 7) // 8))()
        self._ptr = C.addressof(self._buf)
        lib.layered_material_init(self._ptr)

    # ---- construction

    @classmethod
    def from_json(cls, text, name=None):
        """Parses a material document (README.md, "The material file"), or material ``name``
        of a library document ``{"materials": {...}}``."""
        if isinstance(text, str):
            text = text.encode()
        m, err = cls(), _lib.Error()
        st = lib.layered_material_from_json(text, len(text),
                                            None if name is None else name.encode(), m._ptr,
                                            C.byref(err))
        _check(st, err)
        return m

    @classmethod
    def from_dict(cls, d, name=None):
        """As `from_json`, from the document's Python form (dicts, lists, numbers, strings)."""
        return cls.from_json(json.dumps(d, allow_nan=True), name)

    def copy(self):
        m = Material.__new__(Material)
        m._buf = type(self._buf).from_buffer_copy(self._buf)
        m._ptr = C.addressof(m._buf)
        return m

    def with_estimator(self, estimator):
        """A copy that uses another estimator: "unidirectional", "bidirectional",
        "random_walk" or "approximate"."""
        m = self.copy()
        m.estimator = estimator
        return m

    def __getstate__(self):
        # A Python-made descriptor holds no pointers (no texture callback): its bytes are it.
        return bytes(self._buf)

    def __setstate__(self, state):
        self._buf = (C.c_uint64 * ((_lib.MATERIAL_SIZE + 7) // 8)).from_buffer_copy(state)
        self._ptr = C.addressof(self._buf)

    # ---- the leading fields of the descriptor

    def _u32(self, offset):
        return C.c_uint32.from_buffer(self._buf, offset)

    @property
    def num_layers(self):
        return self._u32(_NUM_LAYERS).value

    @property
    def estimator(self):
        v = self._u32(_ESTIMATOR).value
        return _lib.ESTIMATORS[v] if v < len(_lib.ESTIMATORS) else v

    @estimator.setter
    def estimator(self, name):
        if name not in _lib.ESTIMATORS:
            raise ValueError(f"estimator must be one of {_lib.ESTIMATORS}, not {name!r}")
        self._u32(_ESTIMATOR).value = _lib.ESTIMATORS.index(name)

    @property
    def two_sided(self):
        return bool(self._u32(_FLAGS).value & 1)

    def __repr__(self):
        return f"Material(num_layers={self.num_layers}, estimator={self.estimator!r})"

    def validate(self):
        """Raises `LayeredError` (naming layer and field) if the descriptor is invalid."""
        err = _lib.Error()
        _check(lib.layered_validate(self._ptr, C.byref(err)), err)

    # ---- shading

    def eval(self, wi, wo, seed=0, samples=1, threads=0, return_stderr=False):
        """f(wi, wo), without the cosine, as the mean of ``samples`` paths per row: (N, 3).
        With ``return_stderr``, also the standard error of each row's mean (N, 3), 0 when
        samples < 2."""
        wi, wo = _pair(wi, wo)
        n = len(wi)
        f = np.empty((n, 3), np.float32)
        stats = np.empty(n, _lib.STATS_DTYPE) if return_stderr else None
        rows, err = np.zeros(n, np.uint32), _lib.Error()
        st = lib.layered_eval_batch(
            self._ptr, n, None, _addr(wi), _addr(wo), _int(seed, _U64, "seed"),
            _int(samples, _U32, "samples"), _int(threads, _U32, "threads"), _addr(f),
            None if stats is None else _addr(stats), _addr(rows), C.byref(err))
        _check(st, err, rows)
        return (f, np.ascontiguousarray(stats["std_error"])) if return_stderr else f

    def pdf(self, wi, wo, threads=0):
        """The density `sample` gives for MIS (normalised over the sphere): (N,)."""
        wi, wo = _pair(wi, wo)
        n = len(wi)
        p = np.empty(n, np.float32)
        rows, err = np.zeros(n, np.uint32), _lib.Error()
        st = lib.layered_pdf_batch(self._ptr, n, None, _addr(wi), _addr(wo), 0,
                                   _int(threads, _U32, "threads"), _addr(p),
                                   _addr(rows), C.byref(err))
        _check(st, err, rows)
        return p

    def sample(self, wi, seed=0, threads=0):
        """One sampled outgoing direction per row of ``wi``: `Samples` (wo, weight, pdf,
        flags). A delta-lobe sample has the LAYERED_SAMPLE_DELTA flag and pdf 0."""
        wi = np.ascontiguousarray(_dirs(wi, "wi"))
        n = len(wi)
        out = np.empty(n, _lib.SAMPLE_DTYPE)
        rows, err = np.zeros(n, np.uint32), _lib.Error()
        st = lib.layered_sample_batch(self._ptr, n, None, _addr(wi),
                                      _int(seed, _U64, "seed"), _int(threads, _U32, "threads"),
                                      _addr(out), _addr(rows), C.byref(err))
        _check(st, err, rows)
        return Samples(*(np.ascontiguousarray(out[k]) for k in ("wo", "weight", "pdf", "flags")))

    def albedo(self, wi, samples=4096, seed=0, threads=0, return_stderr=False):
        """The directional albedo from each row of ``wi`` (reflected plus transmitted): the
        mean weight of ``samples`` samples, float64 (N, 3); with ``return_stderr`` also its
        standard error. Rows are independent of each other (seeded by (seed, row))."""
        wi = _dirs(wi, "wi")
        samples = _int(samples, _U32, "samples")
        if samples == 0:
            raise ValueError("samples must be positive")
        seed = _int(seed, _U64, "seed")
        mean, se = np.empty((len(wi), 3)), np.empty((len(wi), 3))
        for j, w in enumerate(wi):
            row_seed = lib.layered_batch_seed(seed, j)
            s1, s2 = np.zeros(3), np.zeros(3)
            for c, start in enumerate(range(0, samples, _ALBEDO_CHUNK)):
                k = min(_ALBEDO_CHUNK, samples - start)
                try:
                    weight = self.sample(np.broadcast_to(w, (k, 3)),
                                         lib.layered_batch_seed(row_seed, c), threads).weight
                except LayeredError as e:
                    # The failed call's rows are samples of wi[j]: name j.
                    text = lib.layered_status_str(e.status).decode()
                    raise LayeredError(e.status, f"row {j}: {e.field or 'wi'}: {text}",
                                       field=e.field, row=j) from None
                weight = weight.astype(np.float64)
                s1 += weight.sum(axis=0)
                s2 += np.square(weight).sum(axis=0)
            mean[j] = s1 / samples
            var = np.maximum(s2 / samples - mean[j] ** 2, 0.0)
            se[j] = np.sqrt(var / (samples - 1)) if samples > 1 else 0.0
        return (mean, se) if return_stderr else mean


def load(path, name=None):
    """Reads a material file (or material ``name`` of a library file) into a `Material`."""
    with open(path, "rb") as f:
        return Material.from_json(f.read(), name)


def _json_list(call, path_or_text):
    """One of the library's JSON list calls on a path, or on a document's text as bytes."""
    if isinstance(path_or_text, bytes):
        text = path_or_text
    else:
        with open(path_or_text, "rb") as f:
            text = f.read()
    # Decoded JSON strings are never longer than their quoted text: the buffer always suffices.
    cap = len(text) + 64
    buf, count, err = C.create_string_buffer(cap), C.c_uint32(), _lib.Error()
    st = call(text, len(text), buf, cap, C.byref(count), C.byref(err))
    _check(st, err)
    return [s.decode() for s in buf.raw.split(b"\0")[:count.value]]


def material_names(path_or_text):
    """The names of the materials of a library document (a path, or its text as bytes)."""
    return _json_list(lib.layered_json_material_names, path_or_text)


def textures(path_or_text):
    """The ``"textures"`` list of a library document (image paths; texture id N is entry N)."""
    return _json_list(lib.layered_json_textures, path_or_text)
