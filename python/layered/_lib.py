"""The C library through ctypes: where it is, the prototypes of the calls this package uses,
and the two small structs it reads (`LayeredError`, `LayeredSample`) mirrored from
include/layered.h. The material itself stays opaque: its size is the `struct_size` that
`layered_material_init` writes, so the package does not depend on the descriptor's layout."""

import ctypes as C
import os
import sys
from pathlib import Path

import numpy as np

# The library release this package is written against (major, minor).
ABI = (0, 4)

_NAMES = {"linux": "liblayered.so", "darwin": "liblayered.dylib", "win32": "layered.dll"}
LIB_NAME = _NAMES.get(sys.platform, "liblayered.so")

# LayeredStatus, in the header's order.
STATUS_NAMES = (
    "OK", "NULL_POINTER", "STRUCT_SIZE", "NO_LAYERS", "TOO_MANY_LAYERS", "INVALID_KIND",
    "INVALID_VALUE", "INVALID_LAYOUT", "INVALID_ESTIMATOR", "UNSUPPORTED", "INVALID_DIRECTION",
    "TEXTURE_MISSING", "TEXTURE_VALUE", "JSON_SYNTAX", "JSON_SCHEMA", "JSON_UNKNOWN_MATERIAL",
    "BUFFER_TOO_SMALL", "INVALID_ARGUMENT", "INTERNAL", "UNRESOLVED",
)

# LayeredEstimator.
ESTIMATORS = ("unidirectional", "bidirectional", "approximate", "random_walk")

# LAYERED_SAMPLE_* flags.
SAMPLE_REFLECTION, SAMPLE_TRANSMISSION, SAMPLE_DELTA, SAMPLE_CAP_HIT = 1, 2, 4, 8


class Error(C.Structure):
    _fields_ = [("status", C.c_uint32), ("layer", C.c_int32), ("field", C.c_char_p),
                ("line", C.c_uint32), ("column", C.c_uint32), ("message", C.c_char * 256)]


# LayeredSample and LayeredEvalStats as numpy records: the batch calls write arrays of them.
SAMPLE_DTYPE = np.dtype([("wo", "<f4", 3), ("weight", "<f4", 3), ("pdf", "<f4"),
                         ("flags", "<u4")], align=True)
STATS_DTYPE = np.dtype([("paths", "<u4"), ("vertices", "<u8"), ("cap_hits", "<u4"),
                        ("std_error", "<f4", 3)], align=True)


def _path():
    env = os.environ.get("LAYERED_LIB")
    return Path(env) if env else Path(__file__).with_name(LIB_NAME)


def _load():
    path = _path()
    if not path.exists():
        raise ImportError(f"layered: the C library is not at {path} (reinstall the package, "
                          "or point LAYERED_LIB at liblayered.so)")
    lib = C.CDLL(str(path))
    p, u32, u64, size = C.c_void_p, C.c_uint32, C.c_uint64, C.c_size_t
    protos = {
        "layered_version": (u32, []),
        "layered_status_str": (C.c_char_p, [u32]),
        "layered_material_init": (None, [p]),
        "layered_validate": (u32, [p, p]),
        "layered_material_from_json": (u32, [C.c_char_p, size, C.c_char_p, p, p]),
        "layered_json_material_names": (u32, [C.c_char_p, size, p, size, p, p]),
        "layered_json_textures": (u32, [C.c_char_p, size, p, size, p, p]),
        "layered_batch_seed": (u64, [u64, size]),
        "layered_eval_batch": (u32, [p, size, p, p, p, u64, u32, u32, p, p, p, p]),
        "layered_sample_batch": (u32, [p, size, p, p, u64, u32, p, p, p]),
        "layered_pdf_batch": (u32, [p, size, p, p, p, u64, u32, p, p, p]),
    }
    for name, (res, args) in protos.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    v = lib.layered_version()
    if (v >> 16, (v >> 8) & 0xFF) != ABI:
        raise ImportError(f"layered: {path} is version {v >> 16}.{(v >> 8) & 0xFF}.{v & 0xFF}, "
                          f"this package needs {ABI[0]}.{ABI[1]}")
    return lib, path


lib, LIB_PATH = _load()
assert SAMPLE_DTYPE.itemsize == 32 and STATS_DTYPE.itemsize == 32 and C.sizeof(Error) == 280


def _material_size():
    # struct_size is the first field; 1 MiB is far more than any descriptor.
    scratch = (C.c_uint64 * (1 << 17))()
    lib.layered_material_init(scratch)
    return C.c_uint32.from_buffer(scratch).value


MATERIAL_SIZE = _material_size()
