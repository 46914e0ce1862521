"""cffi build script of the batch plant ``nsklab.plant._arm_batch``
(plant/arm_batch.c).  Run by setuptools through ``cffi_modules``."""

import os

from cffi import FFI

HERE = os.path.dirname(os.path.abspath(__file__))

# As the firmware's: each + and * rounds as Python's does (no FMA contraction,
# no fast math), so a batch arm's bits are its NSKArm's.
COMPILE_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra"]


def _header() -> str:
    with open(os.path.join(HERE, "arm_batch.h")) as f:
        lines = [line for line in f if not line.lstrip().startswith("#")]
    return "".join(lines)


ffibuilder = FFI()
ffibuilder.cdef(_header())
ffibuilder.set_source(
    "nsklab.plant._arm_batch",
    '#include "arm_batch.h"',
    sources=[os.path.relpath(os.path.join(HERE, "arm_batch.c"))],
    include_dirs=[HERE],
    extra_compile_args=COMPILE_FLAGS,
    libraries=["m"],
)
