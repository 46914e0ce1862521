"""cffi build script of the firmware extension ``nsklab.firmware._servo``.

Run by setuptools through ``cffi_modules`` (``pip install .``), or by hand:
``python firmware/_build.py [--sanitize] [--outdir DIR]``.
"""

import glob
import os
import sys

from cffi import FFI

HERE = os.path.dirname(os.path.abspath(__file__))

# The one list of build flags.  Each keeps the C's arithmetic the seed's.
COMPILE_FLAGS = [
    "-std=c99",  # the language servo.c is written in; no GNU extensions
    "-O2",  # optimised, but...
    "-ffp-contract=off",  # ...no fused multiply-add: each * and + rounds to float
    "-fno-fast-math",  # IEEE semantics: no reassociation, NaN and inf kept
    # Speed, not bits: GCC's SLP vectoriser pairs neighbouring float stores into one 8-byte store, and the
    # next 4-byte loads of them stall on store forwarding: control() took 1.6x the seed's loop with it,
    # 1.06x without (issue 22).  A lane of a SIMD op rounds as the scalar op does: the bits are the same.
    "-fno-tree-slp-vectorize",
    "-Wall",  # warnings are bugs here
    "-Wextra",
]

# `make sanitize`: the same code under AddressSanitizer and UBSan.
SANITIZE_FLAGS = [
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",  # a sanitizer report aborts the test run
    "-fno-omit-frame-pointer",
    "-g",
]


def _relative(path):
    """setuptools wants source paths relative to the project root."""
    try:
        return os.path.relpath(path)
    except ValueError:  # another drive (Windows)
        return path
    except OSError:  # no current folder (removed under a run: build_info() imports this for a sidecar)
        return path


def make_ffibuilder(sanitize=False, relative_sources=True):
    ffibuilder = FFI()
    with open(os.path.join(HERE, "servo_cdef.h")) as cdef:
        ffibuilder.cdef(cdef.read())
    extra = SANITIZE_FLAGS if sanitize else []
    # servo.c and the control laws, one file each (laws/law_*.c, laws/law_table.c)
    sources = [os.path.join(HERE, "servo.c"), *sorted(glob.glob(os.path.join(HERE, "laws", "*.c")))]
    ffibuilder.set_source(
        "nsklab.firmware._servo",
        '#include "servo.h"',
        # cffi's own compile() changes directory, setuptools wants relative paths
        sources=[_relative(source) if relative_sources else source for source in sources],
        include_dirs=[HERE],
        extra_compile_args=COMPILE_FLAGS + extra,
        extra_link_args=extra,
        libraries=["m"],
    )
    return ffibuilder


ffibuilder = make_ffibuilder(sanitize=os.environ.get("SERVO_SANITIZE") == "1")

if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sanitize", action="store_true", help="build with ASan + UBSan")
    parser.add_argument("--outdir", default=os.path.dirname(HERE), help="where nsklab/firmware/_servo*.so goes")
    args = parser.parse_args()
    builder = make_ffibuilder(sanitize=args.sanitize, relative_sources=False)
    tmp = os.path.join(args.outdir, "build-cffi")
    so = builder.compile(tmpdir=tmp, verbose=False)
    # compile() writes <tmp>/nsklab/firmware/_servo*.so; move it to <outdir>/nsklab/firmware/
    target_dir = os.path.join(args.outdir, "nsklab", "firmware")
    os.makedirs(target_dir, exist_ok=True)
    target = os.path.join(target_dir, os.path.basename(so))
    os.replace(so, target)
    sys.stdout.write(target + "\n")
