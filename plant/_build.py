"""cffi build script of the batch plant ``nsklab.plant._arm_batch``
(plant/arm_batch.c, and plant/closed_loop.c: one arm and its controller,
many ticks a call; the controller comes as a function pointer, so this
library never links against the firmware's).  Run by setuptools through ``cffi_modules``."""

import os

from cffi import FFI

HERE = os.path.dirname(os.path.abspath(__file__))

# As the firmware's: each + and * rounds as Python's does (no FMA contraction,
# no fast math), so a batch arm's bits are its NSKArm's.
# -fno-builtin-pow: LuGre's rate1 has (v / ws) ** 2, which Python computes with
# libm's pow(); GCC would fold pow(x, 2.0) into x * x, which rounds otherwise for
# about 0.2 % of the values (tests/plant/test_batch.py has one).
COMPILE_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-fno-builtin-pow", "-Wall", "-Wextra"]


def _header() -> str:
    lines = []
    for name in ("arm_batch.h", "closed_loop.h"):
        with open(os.path.join(HERE, name)) as f:
            lines += [line for line in f if not line.lstrip().startswith("#")]
    return "".join(lines)


ffibuilder = FFI()
ffibuilder.cdef(_header())
ffibuilder.set_source(
    "nsklab.plant._arm_batch",
    '#include "arm_batch.h"\n#include "closed_loop.h"',
    sources=[os.path.relpath(os.path.join(HERE, name)) for name in ("arm_batch.c", "closed_loop.c")],
    include_dirs=[HERE],
    extra_compile_args=COMPILE_FLAGS,
    libraries=["m"],
)
