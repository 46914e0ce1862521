"""setuptools entry for the cffi extension; metadata lives in pyproject.toml."""

from setuptools import setup

setup(cffi_modules=["firmware/_build.py:ffibuilder"])
