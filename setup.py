"""Builds lvca._kernel, the C kernel of the LVCA filter (lvca/csrc), at install.

Everything else about the package is in pyproject.toml. The flags are part
of the kernel's contract (lvca/csrc/lvca_kernel.h): no FMA contraction and
no fast-math, so that the kernel rounds exactly as the numpy reference does.
The LVCA FMU (models/LVCA) compiles the same sources with the same flags.
"""
import sys

import numpy
from setuptools import Extension, setup

#: C flags of the kernel (GCC and Clang; MSVC does not contract by default).
KERNEL_CFLAGS = [] if sys.platform == "win32" else [
    "-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra"]

setup(
    ext_modules=[
        Extension(
            "lvca._kernel",
            sources=["lvca/csrc/_kernelmodule.c", "lvca/csrc/lvca_kernel.c", "lvca/csrc/lvca_obstacles.c",
                     "lvca/csrc/lvca_safe.c"],
            depends=["lvca/csrc/lvca_kernel.h", "lvca/csrc/lvca_obstacles.h", "lvca/csrc/lvca_safe.h",
                     "lvca/csrc/pyargs.h"],
            include_dirs=["lvca/csrc", numpy.get_include()],
            extra_compile_args=KERNEL_CFLAGS,
            libraries=[] if sys.platform == "win32" else ["m"],
        ),
        # the ORCA baseline (lvca/csrc/orca.h), bit-identical to lvca.orca's numpy reference
        Extension(
            "lvca._orca",
            sources=["lvca/csrc/_orcamodule.c", "lvca/csrc/orca.c"],
            depends=["lvca/csrc/orca.h", "lvca/csrc/pyargs.h"],
            include_dirs=["lvca/csrc", numpy.get_include()],
            extra_compile_args=KERNEL_CFLAGS,
            libraries=[] if sys.platform == "win32" else ["m"],
        ),
        # the human-operator model of orchestrator.operators for every robot at once,
        # bit-identical to the Python class HumanOperator (same flags as the kernel)
        Extension(
            "orchestrator._operators",
            sources=["orchestrator/csrc/operators.c"],
            extra_compile_args=KERNEL_CFLAGS,
            libraries=[] if sys.platform == "win32" else ["m"],
        ),
        # a whole communication step of the master in one C call (orchestrator.chain): the
        # kernel's sources again, with its flags, so the blocks round as lvca._kernel does
        Extension(
            "orchestrator._step",
            sources=["orchestrator/csrc/step.c", "orchestrator/csrc/step_ops.c", "lvca/csrc/lvca_kernel.c",
                     "lvca/csrc/lvca_obstacles.c", "lvca/csrc/lvca_safe.c"],
            depends=["orchestrator/csrc/step.h", "orchestrator/csrc/fmi_plant.h", "lvca/csrc/lvca_kernel.h",
                     "lvca/csrc/lvca_obstacles.h",
                     "lvca/csrc/lvca_safe.h"],
            include_dirs=["lvca/csrc"],
            extra_compile_args=KERNEL_CFLAGS,
            libraries=[] if sys.platform == "win32" else ["m"],
        ),
    ]
)
