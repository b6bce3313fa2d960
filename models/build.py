"""Build the plant FMUs from the C sources in ``models/`` into the FMU folder.

Usage::

    python -m models.build               # build what is missing or stale
    python -m models.build --force       # rebuild everything
    python -m models.build --check       # exit 1 if an FMU is missing or stale
    python -m models.build --where       # print the FMU folder, build nothing
    python -m models.build --out DIR     # build into DIR instead
    python -m models.build --reference   # also rewrite models/<M>/<M>_out.csv
    python -m models.build --lvca-robots 8   # also build <v>.0/LVCA_8.fmu
    python -m models.build --lvca-robots 8 --lvca-circles 2 --lvca-segments 20  # <v>.0/LVCA_8_c2_s20.fmu

The FMU folder (:func:`output_dir`, ``{fmus}`` in a scenario) is
``$LVCA_FMU_DIR`` when set; else ``fmus/`` at the repository root in a source
checkout (a clone, an editable install); else, for ``pip install .``, a
per-user cache: ``$XDG_CACHE_HOME/lvca-cosim/fmus`` (``~/.cache/lvca-cosim/fmus``)
on Linux, ``~/Library/Caches/lvca-cosim/fmus`` on macOS,
``%LOCALAPPDATA%\\lvca-cosim\\fmus`` on Windows.

Every model folder (``models/<Name>/`` with ``config.h``, ``model.c``,
``FMI2.xml`` and ``FMI3.xml``) gives two FMUs, ``2.0/<Name>.fmu`` and
``3.0/<Name>.fmu`` in that folder. The LVCA filter FMU (``models/LVCA``, with the
kernel sources of ``lvca/csrc``) has its number of robots fixed at build
time: ``LVCA.fmu`` has 4, and ``python -m models.build --lvca-robots N``
also builds ``<v>.0/LVCA_<N>.fmu`` for N robots, from descriptions
generated for N (:mod:`models.lvca_fmu`). Its static obstacles are parameters with a capacity fixed
likewise: 4 circles and 8 segments, or ``--lvca-circles C --lvca-segments S``
for ``<v>.0/LVCA_<N>_c<C>_s<S>.fmu`` (docs/export.md). Each holds the binary for this platform and its C
sources (listed in the FMI 2.0 model description, and in
``sources/buildDescription.xml`` for FMI 3.0), so ``fmpy compile`` or any FMI
tool can rebuild it.

Built FMUs are not committed. A build is pinned by the SHA-256 of everything
that goes into it (sources, descriptions, compiler command, this script),
stored with the FMU's own hash in ``<fmu>.sha256`` beside it; a target is
rebuilt when either no longer matches (so an upgraded install rebuilds its
cached FMUs on first use). Set ``CC`` to choose the C compiler.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import platform
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterator

from models.paths import CACHE_NAME, fmus_folder, is_checkout, user_cache_dir  # noqa: F401
from models.config import (FMI_VERSIONS, IDENTIFIER, MODELS_DIR, TOKEN, BuildError, config_value_references,
                           description_value_references)
# the LVCA FMU's names, also known as models.build.<name> to the callers
from models.lvca_fmu import (LVCA, LVCA_DEFAULT_CIRCLES, LVCA_DEFAULT_ROBOTS, LVCA_DEFAULT_SEGMENTS,
                             LVCA_MAX_OBSTACLES, kernel_sources, lvca_config, lvca_description, lvca_model_dir,
                             lvca_name, lvca_problems)

#: the repository root in a source checkout, else the site-packages folder (lvca/ lies beside models/)
REPO_DIR = MODELS_DIR.parent
SHARED_SOURCES = MODELS_DIR / "src"
FMI_HEADERS = MODELS_DIR / "include"

# Bump when the layout of a built FMU changes, so that old builds go stale.
BUILD_FORMAT = "1"

CFLAGS = [
    "-std=c99", "-O2", "-fPIC", "-shared",
    # only the fmi2*/fmi3* entry points are exported (FMI*_Export in the headers)
    "-fvisibility=hidden",
    # no fused multiply-add: the same source then gives the same bits everywhere
    "-ffp-contract=off",
    "-Wall", "-Wextra",
]

_FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
_SHARED = ("instance.c", "instance.h", "model.h", "rk4.h", "setters.h")


# ---- platform ---------------------------------------------------------------

@dataclass(frozen=True)
class Platform:
    """Where an FMU keeps this machine's binary, and how to name it."""

    fmi2_dir: str        #: binaries/<fmi2_dir>, e.g. ``linux64``
    fmi3_dir: str        #: binaries/<fmi3_dir>, e.g. ``x86_64-linux``
    extension: str       #: ``.so``, ``.dylib`` or ``.dll``
    system: str          #: ``linux``, ``darwin`` or ``windows``

    def binary_dir(self, fmi_version: int) -> str:
        return self.fmi2_dir if fmi_version == 2 else self.fmi3_dir


def host_platform() -> Platform:
    """The FMI platform names of the running interpreter (FMI 2.0 §2.3, FMI 3.0 §2.5.1.1)."""
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "windows"}.get(platform.system())
    if system is None:
        raise BuildError(f"unsupported operating system {platform.system()!r}")
    bits = struct.calcsize("P") * 8  # the interpreter's width, not the kernel's
    machine = platform.machine().lower()
    if machine in ("x86_64", "amd64", "i386", "i686", "x86"):
        arch = "x86_64" if bits == 64 else "x86"
    elif machine in ("arm64", "aarch64"):
        arch = "aarch64" if bits == 64 else "aarch32"
    else:
        arch = machine
    fmi2_system = {"linux": "linux", "darwin": "darwin", "windows": "win"}[system]
    extension = {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}[system]
    return Platform(f"{fmi2_system}{bits}", f"{arch}-{system}", extension, system)


# ---- models and targets -------------------------------------------------------

def model_names() -> list[str]:
    """Names of the model folders under models/ (those with a config.h and model.c)."""
    return sorted(p.name for p in MODELS_DIR.iterdir()
                  if (p / "config.h").is_file() and (p / "model.c").is_file())


def is_source_checkout() -> bool:
    """True when models/ lies in the repository (a clone, an editable install), not in site-packages."""
    return is_checkout(REPO_DIR)


def output_dir() -> Path:
    """The folder of the project's FMUs (``{fmus}`` in a scenario), by :func:`models.paths.fmus_folder`:
    ``$LVCA_FMU_DIR`` when set, else ``<repo>/fmus`` in a source checkout, else
    ``user_cache_dir()/fmus`` (an installed package, whose folder may not be writable)."""
    return fmus_folder(REPO_DIR)


def fmu_path(model: str = "Unicycle", fmi_version: int = 2, *, out_dir: Path | None = None) -> Path:
    """Path of the built FMU, e.g. ``<output_dir()>/2.0/Unicycle.fmu`` (built or not; see ensure_built)."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r}: must be one of {FMI_VERSIONS}")
    if model not in model_names():
        raise ValueError(f"model = {model!r}: no folder models/{model}/ with config.h and model.c; "
                         f"known models: {', '.join(model_names())}")
    return (out_dir or output_dir()) / f"{fmi_version}.0" / f"{model}.fmu"


@dataclass(frozen=True)
class Target:
    """One FMU to build: a model in one FMI version."""

    model: str
    fmi_version: int
    fmu: Path
    description: Path                 #: FMI2.xml or FMI3.xml, becomes modelDescription.xml
    sources: tuple[tuple[str, Path], ...]  #: (name in sources/, file)
    #: the model's folder, when it is not models/<model>/ (e.g. a test model)
    model_dir: Path | None = None
    #: the FMI versions the folder describes (all of them are checked before a build)
    versions: tuple[int, ...] = FMI_VERSIONS

    @property
    def stamp(self) -> Path:
        return self.fmu.with_name(self.fmu.name + ".sha256")

    @property
    def folder(self) -> Path:
        return self.model_dir or MODELS_DIR / self.model


def model_targets(folder: Path, out_dir: Path, versions: tuple[int, ...] = FMI_VERSIONS) -> list[Target]:
    """The targets of one model folder anywhere (``config.h``, ``model.c``, ``FMI<v>.xml``),
    built with the shared sources of models/src into ``out_dir/<v>.0/<folder name>.fmu``."""
    folder = Path(folder).resolve()
    model = folder.name
    result = []
    for version in versions:
        files = [(f"fmi{version}Functions.c", SHARED_SOURCES / f"fmi{version}Functions.c")]
        files += [(name, SHARED_SOURCES / name) for name in _SHARED]
        files += [(name, folder / name) for name in ("config.h", "model.c")]
        files += [(name, FMI_HEADERS / name) for name in _FMI_HEADERS[version]]
        if version == 3:
            files.append(("buildDescription.xml", folder / "buildDescription.xml"))
        result.append(Target(model, version, Path(out_dir) / f"{version}.0" / f"{model}.fmu",
                             folder / f"FMI{version}.xml", tuple(files),
                             None if folder == (MODELS_DIR / model).resolve() else folder, tuple(versions)))
    return result


def targets(out_dir: Path | None = None) -> list[Target]:
    """Every model's FMI 2.0 and 3.0 targets, the LVCA FMU for LVCA_DEFAULT_ROBOTS robots included."""
    out = out_dir or output_dir()
    return [t for model in model_names()
            for t in (lvca_targets(LVCA_DEFAULT_ROBOTS, out) if model == LVCA
                      else model_targets(MODELS_DIR / model, out))]


# ---- the LVCA filter FMU: its targets (models/lvca_fmu.py says what it is) -------------

def lvca_fmu_path(fmi_version: int = 2, n_robots: int = LVCA_DEFAULT_ROBOTS, *,
                  out_dir: Path | None = None, circles: int = LVCA_DEFAULT_CIRCLES,
                  segments: int = LVCA_DEFAULT_SEGMENTS) -> Path:
    """``<out_dir>/<v>.0/LVCA.fmu`` for the default number of robots and obstacle capacity,
    ``LVCA_<n>.fmu`` for another number of robots, ``LVCA_<n>_c<C>_s<S>.fmu`` for another capacity."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r}: must be one of {FMI_VERSIONS}")
    return (out_dir or output_dir()) / f"{fmi_version}.0" / f"{lvca_name(n_robots, circles, segments)}.fmu"


def lvca_targets(n_robots: int = LVCA_DEFAULT_ROBOTS, out_dir: Path | None = None, *,
                 circles: int = LVCA_DEFAULT_CIRCLES, segments: int = LVCA_DEFAULT_SEGMENTS) -> list[Target]:
    """The FMI 2.0 and 3.0 targets of the LVCA FMU for ``n_robots`` and room for ``circles`` and
    ``segments`` obstacles, with the kernel's sources."""
    out = Path(out_dir or output_dir())
    kernel = kernel_sources()
    return [replace(t, fmu=lvca_fmu_path(t.fmi_version, n_robots, out_dir=out, circles=circles, segments=segments),
                    sources=t.sources + kernel)
            for t in model_targets(lvca_model_dir(n_robots, out, circles, segments), out)]


# ---- consistency of config.h and the descriptions ---------------------------

def check_model(model: str, folder: Path | None = None,
                versions: tuple[int, ...] = FMI_VERSIONS) -> list[str]:
    """Every disagreement between config.h, FMI2.xml, FMI3.xml and buildDescription.xml
    (of ``folder``, default models/<model>/; only the descriptions of ``versions``)."""
    folder = folder or MODELS_DIR / model
    where = _relative(folder)
    config = (folder / "config.h").read_text()
    problems: list[str] = []
    enum = config_value_references(model, folder)
    token = TOKEN.search(config)
    identifier = IDENTIFIER.search(config)
    if identifier is None or identifier.group(1) != model:
        problems.append(f"{where}/config.h: MODEL_IDENTIFIER must be {model}")
    for version in versions:
        path = folder / f"FMI{version}.xml"
        if not path.is_file():
            problems.append(f"{where}/{path.name} is missing")
            continue
        name = f"{where}/{path.name}"
        root = ET.parse(path).getroot()
        listed = description_value_references(path)
        if dict(listed) != enum:
            missing = sorted(set(enum) - set(dict(listed)))
            extra = sorted(set(dict(listed)) - set(enum))
            wrong = sorted(n for n, vr in listed if n in enum and enum[n] != vr)
            problems.append(f"{name}: value references differ from config.h "
                            f"(missing {missing}, not in config.h {extra}, different number {wrong})")
        if [vr for _, vr in listed] != sorted(vr for _, vr in listed):
            problems.append(f"{name}: variables must be listed in value-reference order")
        key = "guid" if version == 2 else "instantiationToken"
        if token is None or root.get(key) != token.group(1):
            problems.append(f"{name}: {key} {root.get(key)!r} differs from INSTANTIATION_TOKEN in config.h")
        interfaces = [e for e in root if e.tag in ("CoSimulation", "ModelExchange", "ScheduledExecution")]
        for element in interfaces:
            if element.get("modelIdentifier") != model:
                problems.append(f"{name}: modelIdentifier must be {model!r}")
    build_description = folder / "buildDescription.xml"
    if 3 not in versions:
        pass  # only FMI 3.0 needs a build description
    elif build_description.is_file():
        for config_element in ET.parse(build_description).getroot():
            if config_element.get("modelIdentifier") != model:
                problems.append(f"{where}/buildDescription.xml: modelIdentifier must be {model!r}")
    else:
        problems.append(f"{where}/buildDescription.xml is missing (needed for FMI 3.0)")
    if model == LVCA:
        problems += lvca_problems(folder, where)
    return problems


# ---- hashing and staleness ------------------------------------------------------

def _compiler() -> list[str]:
    return shlex.split(os.environ.get("CC", "cc"))  # CC may be "ccache gcc"


def _compile_command(target: Target, sources_dir: Path, output: Path, plat: Platform) -> list[str]:
    c_files = [str(sources_dir / name) for name, _ in target.sources if name.endswith(".c")]
    link = ["-dynamiclib"] if plat.system == "darwin" else []
    return [*_compiler(), *CFLAGS, *link, f"-I{sources_dir}", *c_files, "-o", str(output), "-lm"]


def source_hash(target: Target) -> str:
    """SHA-256 of everything the FMU is made from."""
    plat = host_platform()
    digest = hashlib.sha256()
    recipe = [BUILD_FORMAT, plat.binary_dir(target.fmi_version), *_compiler(), *CFLAGS]
    digest.update("\0".join(recipe).encode())
    for name, path in [("modelDescription.xml", target.description), *target.sources,
                       ("models/build.py", Path(__file__))]:
        digest.update(b"\0" + name.encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def staleness(target: Target) -> str | None:
    """Why the target must be built (``"first use"``, ``"sources changed"``, ...), or None."""
    if not target.fmu.is_file():
        return "first use"
    try:
        stamp = json.loads(target.stamp.read_text())
    except (OSError, ValueError):
        return "no build stamp"
    if stamp.get("sources") != source_hash(target):
        return "sources changed"
    if stamp.get("fmu") != _file_hash(target.fmu):
        return "FMU modified since it was built"
    return None


# ---- building -----------------------------------------------------------------------

def _relative(path: Path) -> str:
    try:
        return str(path.relative_to(REPO_DIR))
    except ValueError:
        return str(path)


@contextlib.contextmanager
def _build_lock(out_dir: Path) -> Iterator[None]:
    """Serialises builds of several processes (tests, the orchestrator) on one folder."""
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # Windows: no concurrent builds expected there
        yield
        return
    with open(out_dir / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _write_zip(folder: Path, fmu: Path) -> None:
    """A reproducible zip: sorted entries, fixed dates, forward slashes."""
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(folder).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())


def build_target(target: Target) -> Path:
    """Compile one FMU and replace the old one atomically. Returns its path."""
    problems = check_model(target.model, target.folder, target.versions)
    if problems:
        raise BuildError(f"{_relative(target.folder)} is inconsistent:\n  " + "\n  ".join(problems))
    plat = host_platform()
    if plat.system == "windows":
        raise BuildError("building with models/build.py needs a Unix C compiler; on Windows build "
                         "the FMU from its sources with `fmpy compile` (CMake + Visual Studio)")
    compiler = shutil.which(_compiler()[0])
    if compiler is None:
        raise BuildError(f"no C compiler {_compiler()[0]!r} found: install gcc or clang "
                         "(Debian: apt-get install gcc) or set CC")
    target.fmu.parent.mkdir(parents=True, exist_ok=True)
    digest = source_hash(target)
    with tempfile.TemporaryDirectory(dir=target.fmu.parent, prefix=".build-") as tmp:
        stage = Path(tmp) / "fmu"
        sources = stage / "sources"
        sources.mkdir(parents=True)
        shutil.copyfile(target.description, stage / "modelDescription.xml")
        for name, path in target.sources:
            shutil.copyfile(path, sources / name)
        binary_dir = stage / "binaries" / plat.binary_dir(target.fmi_version)
        binary_dir.mkdir(parents=True)
        binary = binary_dir / f"{target.model}{plat.extension}"
        command = _compile_command(target, sources, binary, plat)
        run = subprocess.run(command, capture_output=True, text=True)
        if run.returncode != 0 or not binary.is_file():
            raise BuildError(f"compiling {_relative(target.fmu)} failed:\n  {' '.join(command)}\n"
                             f"{run.stdout}{run.stderr}")
        if run.stderr.strip():
            print(run.stderr, file=sys.stderr)  # warnings: show them, the FMU is still usable
        partial = Path(tmp) / "partial.fmu"
        _write_zip(stage, partial)
        os.replace(partial, target.fmu)
    stamp = {"sources": digest, "fmu": _file_hash(target.fmu),
             "files": [name for name, _ in target.sources]}
    target.stamp.write_text(json.dumps(stamp, indent=1) + "\n")
    return target.fmu


def build_all(force: bool = False, quiet: bool = False, *, out_dir: Path | None = None,
              lvca_robots: int = LVCA_DEFAULT_ROBOTS, lvca_circles: int = LVCA_DEFAULT_CIRCLES,
              lvca_segments: int = LVCA_DEFAULT_SEGMENTS) -> list[Path]:
    """Build every model's FMI 2.0 and FMI 3.0 FMU that is missing or stale.

    Parameters
    ----------
    force
        Rebuild every FMU, stale or not.
    quiet
        Print nothing (errors are still raised).
    out_dir
        Folder for the FMUs; default :func:`output_dir`.
    lvca_robots
        Also build the LVCA FMU for this many robots (``<v>.0/LVCA_<n>.fmu``)
        besides the default ``LVCA.fmu`` for LVCA_DEFAULT_ROBOTS.
    lvca_circles, lvca_segments
        That FMU's obstacle capacity (``LVCA_<n>_c<C>_s<S>.fmu`` unless both are
        the defaults, LVCA_DEFAULT_CIRCLES and LVCA_DEFAULT_SEGMENTS).

    Returns
    -------
    list of pathlib.Path
        The FMUs built by this call (empty when everything was up to date).

    Raises
    ------
    BuildError
        When a model is inconsistent or the compiler fails.
    """
    built: list[Path] = []
    all_targets = targets(out_dir)
    if lvca_name(lvca_robots, lvca_circles, lvca_segments) != LVCA:
        all_targets += lvca_targets(lvca_robots, out_dir, circles=lvca_circles, segments=lvca_segments)
    with _build_lock(all_targets[0].fmu.parent.parent if all_targets else output_dir()):
        for target in all_targets:
            reason = "forced" if force else staleness(target)
            if reason is None:
                if not quiet:
                    print(f"{_relative(target.fmu)} is up to date")
                continue
            start = time.perf_counter()
            build_target(target)
            built.append(target.fmu)
            if not quiet:
                print(f"built {_relative(target.fmu)} from {_relative(target.folder)} ({reason}, "
                      f"{time.perf_counter() - start:.1f} s)")
    return built


def ensure_built(quiet: bool = False, *, out_dir: Path | None = None, fmus=None) -> None:
    """Build the FMUs that are missing or stale, saying so on stderr; silent when all are current.

    The orchestrator calls this before it loads an FMU, so that a new user never
    meets a missing or outdated FMU. ``fmus`` (paths of built FMUs) checks only the targets
    that build them, a scenario's plants: their sources are hashed, not every model's (a run
    calls this once per distinct FMU file, so a fleet costs what one robot does). When one of
    them is missing or stale, every stale target is built, as without ``fmus``; a path no
    default target builds (``LVCA_8.fmu``) checks them all.
    """
    every = targets(out_dir)
    chosen = every
    if fmus is not None:
        wanted = {Path(f).resolve() for f in fmus}
        chosen = [t for t in every if t.fmu.resolve() in wanted] or every
    stale = [(t, r) for t in chosen if (r := staleness(t)) is not None]
    if stale and chosen is not every:
        stale = [(t, r) for t in every if (r := staleness(t)) is not None]
    if not stale:
        return
    lock_dir = stale[0][0].fmu.parent.parent
    with _build_lock(lock_dir):
        for target, _ in stale:
            reason = staleness(target)  # another process may have built it meanwhile
            if reason is None:
                continue
            if not quiet:
                print(f"building {_relative(target.fmu)} from {_relative(target.folder)} ({reason}) ...",
                      file=sys.stderr, flush=True)
            build_target(target)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m models.build", description=__doc__.split("\n\n")[0])
    parser.add_argument("--force", action="store_true", help="rebuild every FMU")
    parser.add_argument("--quiet", action="store_true", help="print nothing")
    parser.add_argument("--check", action="store_true",
                        help="build nothing; exit 1 if an FMU is missing or stale")
    parser.add_argument("--where", action="store_true",
                        help="print the FMU folder ({fmus} in a scenario) and build nothing")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="build into DIR (default: $LVCA_FMU_DIR, else fmus/ in a source "
                             "checkout, else the per-user cache; see --where)")
    parser.add_argument("--reference", action="store_true",
                        help="after building, rewrite models/<Model>/<Model>_out.csv from the FMI 2.0 FMU")
    parser.add_argument("--lvca-robots", type=int, default=LVCA_DEFAULT_ROBOTS, metavar="N",
                        help=f"also build the LVCA FMU for N robots, as <v>.0/LVCA_<N>.fmu "
                             f"(LVCA.fmu always has {LVCA_DEFAULT_ROBOTS})")
    parser.add_argument("--lvca-circles", type=int, default=LVCA_DEFAULT_CIRCLES, metavar="C",
                        help=f"room for C circle obstacles in that LVCA FMU, as <v>.0/LVCA_<N>_c<C>_s<S>.fmu "
                             f"(LVCA.fmu has {LVCA_DEFAULT_CIRCLES})")
    parser.add_argument("--lvca-segments", type=int, default=LVCA_DEFAULT_SEGMENTS, metavar="S",
                        help=f"room for S segment obstacles (walls, polygon edges) in that LVCA FMU "
                             f"(LVCA.fmu has {LVCA_DEFAULT_SEGMENTS})")
    parser.add_argument("--lvca-descriptions", action="store_true",
                        help=f"rewrite models/LVCA/FMI2.xml and FMI3.xml from models/LVCA/config.h "
                             f"(after changing the variables), then build")
    args = parser.parse_args(argv)
    out = args.out.expanduser().resolve() if args.out else output_dir()
    if out.exists() and not out.is_dir():
        parser.error(f"the FMU folder {out} is a file; give a folder with --out DIR or LVCA_FMU_DIR")
    if args.out and args.reference:
        parser.error("--reference simulates the FMUs of the default folder; set LVCA_FMU_DIR "
                     "instead of --out")
    if args.where:
        print(out)
        return 0
    try:
        if args.lvca_descriptions:
            for version in FMI_VERSIONS:
                path = MODELS_DIR / LVCA / f"FMI{version}.xml"
                path.write_text(lvca_description(LVCA_DEFAULT_ROBOTS, version))
                if not args.quiet:
                    print(f"wrote {_relative(path)}")
        if args.check:
            stale = [(t, r) for t in targets(out) if (r := staleness(t)) is not None]
            for target, reason in stale:
                print(f"{_relative(target.fmu)}: {reason}")
            return 1 if stale else 0
        build_all(force=args.force, quiet=args.quiet, out_dir=out, lvca_robots=args.lvca_robots,
                  lvca_circles=args.lvca_circles, lvca_segments=args.lvca_segments)
        if args.reference:
            from models import reference
            for model in reference.SCHEDULES:  # the LVCA FMU has no reference run
                path = reference.write_reference(model, fmu_path(model, 2))
                if not args.quiet:
                    print(f"wrote {_relative(path)}")
    except BuildError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"error: cannot build into {out}: {error}; give another folder with --out DIR "
              "or LVCA_FMU_DIR", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
