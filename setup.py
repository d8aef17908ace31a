"""Build of the compiled core ``ballast._core`` from ``ext/``.

Flags are safe defaults for anything shipped or run in CI: ``-O3`` and the x86-64-v2 ISA baseline
(the one NumPy 2 requires). ``BALLAST_ARCH=native`` opts in to host-specific code for local
benchmarks only (results then differ in the last bits through FMA contraction). ``-ffast-math`` is
never used: gcc links crtfastmath, which turns on flush-to-zero for the whole Python process.
"""
import os
import platform

import numpy as np
from Cython.Build import cythonize
from setuptools import Extension, setup

arch = os.environ.get("BALLAST_ARCH", "x86-64-v2")
cflags = ["-O3", "-std=c11", "-fopenmp", "-fno-math-errno", "-ffp-contract=off",
          "-Wall", "-Wno-unused-function"]
if arch and platform.machine() in ("x86_64", "AMD64"):
    cflags.append(f"-march={arch}")

sources = ["ext/_core.pyx"] + sorted(
    os.path.join("ext", f) for f in os.listdir("ext") if f.endswith(".c") and f != "_core.c")

ext = Extension(
    "ballast._core",
    sources=sources,
    include_dirs=[np.get_include(), "ext"],
    define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
    extra_compile_args=cflags,
    extra_link_args=["-fopenmp"],
)

setup(ext_modules=cythonize([ext], language_level=3, include_path=["ext"],
                            compiler_directives={"boundscheck": False, "wraparound": False,
                                                 "cdivision": True}))
