"""Build of reliefkit's compiled kernels (Cython); everything else is in pyproject.toml.

The per-vertex, per-texel and per-hit loops are Cython modules (``*.pyx``
beside the Python modules that call them), compiled to C when the package is
installed, so that no command pays a first-use compilation (a numba JIT cost
a first bake ~16 s). They need a C compiler and Python's headers at install
time (Debian: ``apt-get install build-essential python3-dev``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from Cython.Build import cythonize
from setuptools import Extension, setup

HERE = Path(__file__).parent
# -O3: the kernels are plain loops the compiler vectorises; no -march=native, so a built wheel runs
# on any x86-64 / arm64 machine of its platform
_COMPILE = [] if sys.platform == "win32" else ["-O3", "-fno-math-errno"]

_extensions = [
    Extension(
        ".".join(path.relative_to(HERE / "src").with_suffix("").parts),
        [str(path.relative_to(HERE))],
        extra_compile_args=_COMPILE,
    )
    for path in sorted((HERE / "src" / "reliefkit").rglob("*.pyx"))
]

setup(
    ext_modules=cythonize(
        _extensions,
        language_level=3,
        # the kernels check their inputs in Python before the loops; in the loops, C semantics
        compiler_directives={
            "boundscheck": False,
            "wraparound": False,
            "initializedcheck": False,
            "cdivision": True,
            "embedsignature": True,
        },
        quiet=True,
        nthreads=int(os.environ.get("RELIEFKIT_BUILD_JOBS", "0")) or None,
    )
)
