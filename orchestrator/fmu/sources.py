"""Extracting plant FMUs for a run, and building the binary of an FMU that ships only C sources."""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import fmpy
from fmpy.model_description import ModelDescription

from ..errors import FMUError
from .description import load_description, supported_platforms

#: Preprocessor definitions for building a source-only FMU into a shared library.
#: Source FMUs that follow the Reference-FMUs convention prefix every FMI function with
#: MODEL_IDENTIFIER_ unless DISABLE_PREFIX is defined (FMI 2 and 3); the FMI 3.0 standard
#: header drops any FMI3_FUNCTION_PREFIX when FMI3_OVERRIDE_FUNCTION_PREFIX is defined.
#: A shared library must export the plain names (fmi3DoStep, not Model_fmi3DoStep), which
#: fmpy's CMake project only ensures on Windows (it defines FMI3_FUNCTION_PREFIX empty there).
UNPREFIXED = ("DISABLE_PREFIX", "FMI3_OVERRIDE_FUNCTION_PREFIX")


class FMUCache:
    """Extracts each distinct FMU file once per run and removes it afterwards."""

    def __init__(self):
        self._dirs: dict[Path, tuple[Path, ModelDescription]] = {}

    def get(self, path: Path) -> tuple[Path, ModelDescription]:
        path = Path(path).resolve()
        if path not in self._dirs:
            md = load_description(path)
            unzip = Path(fmpy.extract(str(path)))
            platforms = supported_platforms(path)
            if fmpy.platform not in platforms:
                compile_from_sources(path, unzip)
            self._dirs[path] = (unzip, md)
        return self._dirs[path]

    def close(self) -> None:
        for unzip, _ in self._dirs.values():
            shutil.rmtree(unzip, ignore_errors=True)
        self._dirs.clear()


def compile_flags() -> dict[str, str]:
    """CMake cache entries that build a source FMU with unprefixed FMI function names."""
    defines = " ".join(f"-D{name}" for name in UNPREFIXED)
    return {f"CMAKE_{lang}_FLAGS:STRING": f"{os.environ.get(env, '')} {defines}".strip()
            for lang, env in (("C", "CFLAGS"), ("CXX", "CXXFLAGS"))}


def compile_from_sources(path: Path, unzip: Path) -> None:
    """Build the platform binary of an FMU that ships only C sources, in its extracted copy ``unzip``.

    The same CMake project as ``fmpy compile``, with :func:`compile_flags`; the compiler's
    output is kept off the terminal and quoted in the error if the build fails.
    """
    from fmpy.build import create_cmake_settings

    project = Path(fmpy.__file__).parent / "c-code"
    fail = f"FMU {str(path)!r} has no binary for {fmpy.platform} and building one from its sources failed"
    with tempfile.TemporaryDirectory(prefix="lvca-build-") as build:
        try:
            create_cmake_settings(unzip, build, cmake_options=compile_flags())
        except Exception as exc:  # fmpy raises bare exceptions for a bad build description
            raise FMUError(f"{fail}: its build description cannot be used ({exc}); export the FMU "
                           f"with a binary for {fmpy.platform}") from exc
        for command in (["cmake", "-S", str(project), "-B", build],
                        ["cmake", "--build", build, "--target", "install", "--config", "Release"]):
            try:
                done = subprocess.run(command, capture_output=True, text=True)
            except OSError as exc:
                raise FMUError(f"{fail}: {exc}; install CMake and a C compiler, or export the FMU with "
                               f"a binary for {fmpy.platform}") from exc
            if done.returncode != 0:
                said = (done.stdout + done.stderr).strip().splitlines()
                errors = [line for line in said if "error" in line.lower()] or said
                raise FMUError(f"{fail} ({' '.join(command[:2])} exited with status {done.returncode}): "
                               f"{' | '.join(line.strip() for line in errors[-8:])}. "
                               f"Try `fmpy compile {path}` and read the whole compiler output")
