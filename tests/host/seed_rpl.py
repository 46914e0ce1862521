"""The seed's Upload_Table1() and read_parameter() (tests/seed/upload_seed.c),
compiled through cffi, on the project's firmware memory: the oracle of the
lab-file writers and readers."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile

import numpy as np
from cffi import FFI

from nsklab.firmware import BASE_ADDRESS

SEED_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "seed")
CDEF = """
extern int nPts, nStayPts;
extern unsigned long addr_TF_output, addr_VF_csaveflag;
extern unsigned long addr_TF_q1, addr_TF_q2, addr_TF_dq1, addr_TF_dq2, addr_TF_ddq1, addr_TF_ddq2;
void seed_set_memory(const float *words, unsigned long base, unsigned long count);
void seed_set_put_buffer(unsigned long *addresses, float *values, int max);
int seed_put_count(void);
void seed_set_paths(const char *aaaref, const char *aaact, const char *addresss);
void Upload_Table1(char *astr);
void read_parameter(void);
"""
_lib = None
_ffi = None
_keep = []


def _build():
    global _lib, _ffi
    if _lib is None:
        tmp = tempfile.mkdtemp(prefix="nsklab-seed-rpl-")
        ffi = FFI()
        ffi.cdef(CDEF)
        ffi.set_source("_upload_seed", CDEF, sources=[os.path.join(SEED_DIR, "upload_seed.c")],
                       extra_compile_args=["-std=gnu89", "-O1", "-w"])  # fmt: skip
        ffi.compile(tmpdir=tmp)
        sys.path.insert(0, tmp)
        try:
            import _upload_seed
        finally:
            sys.path.remove(tmp)
            shutil.rmtree(tmp, ignore_errors=True)  # the loaded library stays mapped; nothing is left in /tmp
        _ffi, _lib = _upload_seed.ffi, _upload_seed.lib
    return _ffi, _lib


def upload_table1(fw, folder, npts: int, nstay: int = 0, astr: str = "") -> None:
    """The seed's Upload_Table1() on `fw`'s memory: writes folder/aaaref.c and
    folder/aaact.c (or `astr`, a path, as aaa.c's saveto would give it)."""
    ffi, lib = _build()
    words = np.frombuffer(fw.snapshot(), dtype=np.float32).copy()
    buffer = ffi.from_buffer("float[]", words)
    _keep[:] = [words, buffer]
    lib.seed_set_memory(buffer, BASE_ADDRESS, len(words))
    for name in ("TF_output", "VF_csaveflag", "TF_q1", "TF_q2", "TF_dq1", "TF_dq2", "TF_ddq1", "TF_ddq2"):
        setattr(lib, f"addr_{name}", fw.address(name))
    lib.nPts, lib.nStayPts = npts, nstay
    paths = [ffi.new("char[]", os.fsencode(os.path.join(folder, n))) for n in ("aaaref.c", "aaact.c", "addresss.c")]
    _keep.extend(paths)
    lib.seed_set_paths(*paths)
    lib.Upload_Table1(ffi.new("char[]", os.fsencode(astr)))


def read_parameter(path, scratch) -> list[tuple[int, float]]:
    """The seed's read_parameter() on `path`: the (address, float32 value)
    writes it makes (it also empties scratch/aaact.c, as the seed does)."""
    ffi, lib = _build()
    addresses, values = ffi.new("unsigned long[4096]"), ffi.new("float[4096]")
    lib.seed_set_put_buffer(addresses, values, 4096)
    paths = [
        ffi.new("char[]", os.fsencode(p))
        for p in (os.path.join(scratch, "aaaref.c"), os.path.join(scratch, "aaact.c"), os.fspath(path))
    ]
    lib.seed_set_paths(*paths)
    lib.read_parameter()
    n = min(lib.seed_put_count(), 4096)
    return [(int(addresses[i]), float(values[i])) for i in range(n)]
