#!/usr/bin/env python3
"""Calls liblayered from Python through ctypes on liblayered.so: the "any language that can
read a C header" path. The structs below mirror include/layered.h by hand; `struct_size`
(written by layered_material_init) catches a mismatch.

    cargo build --release && python3 c_examples/python/layered_ctypes.py

The library is looked up in $LAYERED_LIB (a path to liblayered.so), else target/release/.
Exits non-zero if any check fails.
"""
import ctypes as C
import math
import os
import sys

MAX_LAYERS = 64
NO_TEXTURE = 0  # texture ids start at 1
ABI_VERSION = 2  # the LAYERED_ABI_VERSION these mirrored structs follow
DIELECTRIC, CONDUCTOR, DIFFUSE, MEDIUM = 1, 2, 3, 4
STATUS_OK = 0


class Param(C.Structure):
    _fields_ = [("value", C.c_float * 3), ("texture", C.c_int32)]


class Layer(C.Structure):
    _fields_ = [("kind", C.c_uint32), ("ior", Param), ("eta", Param), ("k", Param),
                ("alpha_u", Param), ("alpha_v", Param), ("albedo", Param),
                ("normal_map", C.c_int32), ("thickness", Param), ("sigma_t", Param), ("g", Param),
                ("phase", C.c_uint32), ("sggx_diag", Param), ("sggx_offdiag", Param)]


TEXTURE_FN = C.CFUNCTYPE(None, C.c_void_p, C.c_void_p, C.POINTER(C.c_float))


class Material(C.Structure):
    _fields_ = [("struct_size", C.c_uint32), ("num_layers", C.c_uint32),
                ("exterior_ior", C.c_float), ("estimator", C.c_uint32), ("flags", C.c_uint32),
                ("texture_fn", C.c_void_p), ("texture_user", C.c_void_p),
                ("layers", Layer * MAX_LAYERS)]


class Error(C.Structure):
    _fields_ = [("status", C.c_uint32), ("layer", C.c_int32), ("field", C.c_char_p),
                ("line", C.c_uint32), ("column", C.c_uint32), ("message", C.c_char * 256)]


class Sample(C.Structure):
    _fields_ = [("wo", C.c_float * 3), ("weight", C.c_float * 3), ("pdf", C.c_float),
                ("flags", C.c_uint32)]


class EvalStats(C.Structure):
    _fields_ = [("paths", C.c_uint32), ("vertices", C.c_uint64), ("cap_hits", C.c_uint32),
                ("std_error", C.c_float * 3)]


def load():
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.environ.get("LAYERED_LIB") or os.path.join(here, "..", "..", "target", "release",
                                                         "liblayered.so")
    lib = C.CDLL(path)
    f3 = C.POINTER(C.c_float)
    lib.layered_version.restype = C.c_uint32
    lib.layered_abi_version.restype = C.c_uint32
    lib.layered_status_str.argtypes = [C.c_uint32]
    lib.layered_status_str.restype = C.c_char_p
    lib.layered_material_init.argtypes = [C.POINTER(Material)]
    lib.layered_material_init.restype = None
    lib.layered_validate.argtypes = [C.POINTER(Material), C.POINTER(Error)]
    lib.layered_validate.restype = C.c_uint32
    lib.layered_eval_ex.argtypes = [C.POINTER(Material), C.c_void_p, f3, f3, C.c_uint64,
                                    C.c_uint32, f3, C.POINTER(EvalStats)]
    lib.layered_eval_ex.restype = C.c_uint32
    lib.layered_sample.argtypes = [C.POINTER(Material), C.c_void_p, f3, C.c_uint64,
                                   C.POINTER(Sample)]
    lib.layered_sample.restype = C.c_uint32
    lib.layered_pdf.argtypes = [C.POINTER(Material), C.c_void_p, f3, f3, C.c_uint64, f3]
    lib.layered_pdf.restype = C.c_uint32
    lib.layered_material_from_json.argtypes = [C.c_char_p, C.c_size_t, C.c_char_p,
                                               C.POINTER(Material), C.POINTER(Error)]
    lib.layered_material_from_json.restype = C.c_uint32
    return lib


def vec(*xs):
    return (C.c_float * 3)(*xs)


def main():
    lib = load()
    v = lib.layered_version()
    print("liblayered %d.%d.%d via ctypes" % (v >> 16, (v >> 8) & 0xFF, v & 0xFF))
    if lib.layered_abi_version() != ABI_VERSION:
        sys.exit("ABI mismatch: library %d, these bindings %d"
                 % (lib.layered_abi_version(), ABI_VERSION))
    failures = []

    m = Material()
    lib.layered_material_init(C.byref(m))
    if m.struct_size != C.sizeof(Material):
        sys.exit("struct mismatch: library sizeof(LayeredMaterial) = %d, Python %d"
                 % (m.struct_size, C.sizeof(Material)))
    # Rough coat over a white diffuse base: no absorption anywhere, so the albedo is ~1.
    m.num_layers = 2
    m.layers[0].kind = DIELECTRIC
    m.layers[0].ior.value[0] = 1.5
    m.layers[0].alpha_u.value[0] = m.layers[0].alpha_v.value[0] = 0.3
    m.layers[1].kind = DIFFUSE
    m.layers[1].albedo.value[:] = [1.0, 1.0, 1.0]
    err = Error()
    st = lib.layered_validate(C.byref(m), C.byref(err))
    if st != STATUS_OK:
        sys.exit("validate: %s" % err.message.decode())

    wi, wo, f = vec(0.2, 0.1, 0.97), vec(-0.5, 0.3, 0.81), vec(0, 0, 0)
    stats = EvalStats()
    st = lib.layered_eval_ex(C.byref(m), None, wi, wo, 1, 2048, f, C.byref(stats))
    print("eval   f = (%.4f, %.4f, %.4f), %d paths" % (f[0], f[1], f[2], stats.paths))
    if st != STATUS_OK or not all(math.isfinite(x) and x > 0 for x in f):
        failures.append("eval: status %s, f %s" % (lib.layered_status_str(st).decode(), list(f)))

    # BSDF sampling: the mean weight of many samples is the directional albedo. Nothing in
    # this stack absorbs, so it must not exceed 1 (the image-space white furnace in tests/host.rs
    # checks how close to 1 it is).
    n, total = 4000, 0.0
    for i in range(n):
        s = Sample()
        st = lib.layered_sample(C.byref(m), None, wi, 1000 + i, C.byref(s))
        if st != STATUS_OK:
            failures.append("sample: %s" % lib.layered_status_str(st).decode())
            break
        if s.flags:
            total += s.weight[0]
    print("sample mean weight (albedo) = %.4f" % (total / n))
    if not 0.0 < total / n <= 1.03:
        failures.append("albedo: mean sample weight %.4f, expected in (0, 1]" % (total / n))

    pdf = C.c_float()
    st = lib.layered_pdf(C.byref(m), None, wi, wo, 0, C.byref(pdf))
    print("pdf    p = %.4f" % pdf.value)
    if st != STATUS_OK or not pdf.value > 0:
        failures.append("pdf: %s %f" % (lib.layered_status_str(st).decode(), pdf.value))

    # The JSON loader, and a clear error for a bad document.
    doc = b'{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": [0.1, 0.1]},' \
          b' {"interface": "diffuse", "albedo": [0.5, 0.5, 0.5]}]}'
    j = Material()
    st = lib.layered_material_from_json(doc, len(doc), None, C.byref(j), C.byref(err))
    print("json   %s, %d layers" % (lib.layered_status_str(st).decode(), j.num_layers))
    if st != STATUS_OK or j.num_layers != 2:
        failures.append("json: %s" % err.message.decode())
    bad = b'{"layers": [{"interface": "dielectric", "ior": -2, "alpha": 0.1}]}'
    st = lib.layered_material_from_json(bad, len(bad), None, C.byref(j), C.byref(err))
    print("json   bad document -> %s: %s" % (lib.layered_status_str(st).decode(),
                                              err.message.decode()))
    if st == STATUS_OK:
        failures.append("json: a negative IOR was accepted")

    if failures:
        for f_ in failures:
            print("FAIL:", f_, file=sys.stderr)
        sys.exit(1)
    print("ok")


if __name__ == "__main__":
    main()
