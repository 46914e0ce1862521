"""setuptools entry: the four top-level folders installed as one namespace.

firmware/, plant/, traj/ and host/ stay where they are in the checkout and are
installed as nsklab.firmware, nsklab.plant, nsklab.traj and nsklab.host;
nsklab itself is a namespace package, so no other top-level name reaches
site-packages.  Every subpackage (any folder with an __init__.py) is found
here, none is listed by hand.  Metadata lives in pyproject.toml; the cffi
extensions nsklab.firmware._servo and nsklab.plant._arm_batch are built from
firmware/_build.py and plant/_build.py.  The console command `rpl` is the
shell script host/launcher/rpl, which starts the console script nsklab-rpl
(pyproject.toml) with SIGINT blocked until the program can catch it.
"""

from setuptools import find_packages, setup

ROOMS = ("firmware", "plant", "traj", "host")

packages = [f"nsklab.{name}" for name in find_packages(include=[*ROOMS, *(f"{room}.*" for room in ROOMS)])]

setup(
    packages=packages,
    package_dir={f"nsklab.{room}": room for room in ROOMS},
    package_data={"nsklab.firmware": ["*.h", "*.c", "laws/*.h", "laws/*.c"], "nsklab.plant": ["*.h", "*.c"]},
    scripts=["host/launcher/rpl"],  # the console command; see its comment and host/entry.py
    cffi_modules=["firmware/_build.py:ffibuilder", "plant/_build.py:ffibuilder"],
)
