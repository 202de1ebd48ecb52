"""What a self-contained Python FMU carries: the CPython it runs on, so that the host needs none.

``hopper-cosim build --self-contained`` puts under ``resources/python/`` (the loader's "home"):

- ``lib/libpython3.11.so.1.0``: the build's CPython shared library (stripped of its debugging
  sections when ``strip`` is at hand: 23 MB to 6 MB for a pyenv build);
- ``lib/python3.11/``: the standard-library modules the FMU imports, each as its source with its
  bytecode beside it (unchecked-hash ``.pyc``: never compared with the source, never rewritten),
  and ``lib/python3.11/lib-dynload/``: the standard library's extension modules among them;
- ``lib/python3.11/site-packages/``: the packages the FMU needs besides its resources (numpy for
  the ground), with the libraries their wheels bundle (``numpy.libs``).

The FMU's own Python files (its script, the adapter, the physics package, pythonfmu's Python
part) get their bytecode beside them too, and the record says ``self_contained=1`` with every
path relative to ``resources/``: the loader then starts that CPython isolated from the host (no
environment variables, user site or site module, no bytecode written).

Which standard-library modules is found, not guessed: the union of

1. what the interpreter imports to start (a child ``python -I -S`` lists its ``sys.modules``),
   and the whole ``encodings`` package (codecs are looked up by name while running);
2. the import closure of the FMU's script over its resources (:mod:`modulefinder`: every import
   statement, those inside functions too, but not those of code that runs only when a module is
   the main script: its ``if __name__ == "__main__":`` blocks and the functions only they call),
   the packages it needs left out;
3. what a child imports when it imports the script and the packages it needs (what numpy
   imports of the standard library) and runs the FMU's lazily importing paths
   (:attr:`FmuSpec.exercise`): numpy's generator imports ``secrets`` only when the ground's
   random terrain draws, and without that the carried ground failed there with
   ``ModuleNotFoundError: No module named 'secrets'``.
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import io
import marshal
import modulefinder
import py_compile
import shutil
import struct
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

from fmus.packaging.cpython import libpython, package_folder

__all__ = ["HOME", "SelfContainedError", "bundle_runtime", "compile_bytecode", "needed_libraries", "self_contained_record",
           "stdlib_modules", "system_libraries"]

HOME = "python"
"""The bundled CPython's home, inside ``resources/``."""
_VERSION = f"{sys.version_info.major}.{sys.version_info.minor}"
_STDLIB = f"lib/python{_VERSION}"
_SITE = f"{_STDLIB}/site-packages"


class SelfContainedError(RuntimeError):
    """A self-contained FMU cannot be made with this Python (the reason says what is missing)."""


@functools.cache
def _stdlib_folders() -> tuple[Path, Path]:
    """This CPython's standard library and its extension modules' folder (``lib-dynload``)."""
    stdlib = Path(sysconfig.get_paths()["stdlib"]).resolve()
    dynload = Path(sysconfig.get_config_var("DESTSHARED") or stdlib / "lib-dynload").resolve()
    return stdlib, dynload


def _shared_library() -> Path:
    """This CPython's shared library: its soname (:func:`~fmus.packaging.cpython.libpython`)
    in its library folder, where a CPython built without a shared interpreter may have one too
    (Debian's).

    Raises
    ------
    SelfContainedError
        When there is none: a CPython built without ``--enable-shared`` and no ``libpython``.
    """
    library = Path(sysconfig.get_config_var("LIBDIR") or "") / libpython()[1]
    if not library.is_file():
        raise SelfContainedError(f"a self-contained FMU carries CPython's shared library, and this CPython ({sys.executable}) "
                                 f"has none at {library}: use a CPython built with --enable-shared (pyenv: "
                                 "PYTHON_CONFIGURE_OPTS=--enable-shared), or install its library (Debian: apt install "
                                 f"libpython{_VERSION})")
    return library


# The child of steps 1 and 3: imports what it is given, runs the exercise, prints every
# module's file (one per line, name TAB file) using nothing but sys, so that it adds no module
# of its own.
_CHILD = """
import sys
folders, imports, exercise = sys.argv[1].split(chr(31)), sys.argv[2].split(","), sys.argv[3]
sys.path[:0] = [f for f in folders if f]
for name in imports:
    if name:
        __import__(name)
if exercise:
    exec(exercise, {})
for name, module in list(sys.modules.items()):
    print(name + chr(9) + str(getattr(module, "__file__", None) or ""))
"""


def _imported_by_a_child(folders: list[Path], imports: list[str], exercise: str = "") -> set[Path]:
    """The files of every module a child ``python -I -S`` has imported after importing
    ``imports`` with ``folders`` first on its path and running ``exercise``."""
    done = subprocess.run([sys.executable, "-I", "-S", "-c", _CHILD, chr(31).join(map(str, folders)), ",".join(imports),
                           exercise], capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        raise SelfContainedError(f"finding the modules the FMU imports failed: {done.stderr.strip()[-2000:]}")
    return {Path(line.split("\t", 1)[1]).resolve() for line in done.stdout.splitlines() if "\t" in line and line.split("\t", 1)[1]}


def _bytecode(source: Path, display: str) -> bytes:
    """``source`` compiled as an unchecked-hash ``.pyc`` (``display``: its name in tracebacks),
    once per process and version of the file: a build of the whole set compiles each
    standard-library file once."""
    stamp = source.stat()
    return _compiled(source, display, stamp.st_mtime_ns, stamp.st_size)


@functools.cache
def _compiled(source: Path, display: str, mtime_ns: int, size: int) -> bytes:
    """:func:`_bytecode` for one version of ``source`` (its time stamp and size are the key)."""
    with tempfile.TemporaryDirectory(prefix="hopper-pyc-") as scratch:
        target = Path(scratch) / "module.pyc"
        py_compile.compile(str(source), cfile=str(target), dfile=display, doraise=True,
                           invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)
        return target.read_bytes()


def _is_main_guard(node: ast.stmt) -> bool:
    """``if __name__ == "__main__":`` (either way round)."""
    if not (isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and len(node.test.ops) == 1
            and isinstance(node.test.ops[0], ast.Eq)):
        return False
    sides = [node.test.left, *node.test.comparators]
    return (any(isinstance(side, ast.Name) and side.id == "__name__" for side in sides)
            and any(isinstance(side, ast.Constant) and side.value == "__main__" for side in sides))


def _names(nodes: list[ast.AST]) -> set[str]:
    """Every name loaded in ``nodes``."""
    return {node.id for tree in nodes for node in ast.walk(tree) if isinstance(node, ast.Name)}


def _without_main_script_code(tree: ast.Module) -> ast.Module:
    """``tree`` without the code that runs only when the module is the main script: its
    ``if __name__ == "__main__":`` blocks and the top-level functions that only they call."""
    def function(node: ast.stmt) -> str | None:
        return node.name if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) else None

    guards = [node for node in tree.body if _is_main_guard(node)]
    rest = [node for node in tree.body if not _is_main_guard(node)]
    called = {function(node) for node in rest} & _names(guards)
    dropped = called - _names([node for node in rest if function(node) not in called])
    tree.body = [node for node in rest if function(node) not in dropped]
    return tree


@functools.cache
def _scanned(source: Path, mtime_ns: int, size: int) -> bytes:
    """What :class:`_Finder` scans of ``source``: its code without what runs only when it is
    the main script (:func:`_without_main_script_code`), as a ``.pyc`` image. That code imports
    what a module's self-test needs: pickle's ``_test`` imports doctest, which brings in pdb,
    pydoc, an HTTP server, unittest and asyncio, none of which an import runs."""
    tree = _without_main_script_code(ast.parse(source.read_bytes(), str(source)))
    code = compile(tree, str(source), "exec", dont_inherit=True)
    return importlib.util.MAGIC_NUMBER + bytes(12) + marshal.dumps(code)


class _Finder(modulefinder.ModuleFinder):
    """:class:`modulefinder.ModuleFinder` that scans each source without its main-script blocks
    (:func:`_scanned`), each once per process: a build of the whole set scans each
    standard-library file once."""

    def load_module(self, fqname, fp, pathname, file_info):
        suffix, _, kind = file_info
        if kind == modulefinder._PY_SOURCE:
            path = Path(pathname).resolve()
            stamp = path.stat()
            scanned = _scanned(path, stamp.st_mtime_ns, stamp.st_size)
            fp, file_info = io.BytesIO(scanned), (suffix, "rb", modulefinder._PY_COMPILED)
        return super().load_module(fqname, fp, pathname, file_info)


def stdlib_modules(resources: Path, script: str, needs: tuple[str, ...], exercise: str = "") -> list[Path]:
    """The standard library's files the FMU whose resources are ``resources`` imports (module
    ``script`` is its entry): steps 1 to 3 of the module's text, sorted."""
    stdlib, dynload = _stdlib_folders()
    files = _imported_by_a_child([], [])  # step 1: the interpreter's own start
    files |= {p.resolve() for p in (stdlib / "encodings").glob("*.py")}
    finder = _Finder(path=[str(resources), str(stdlib), str(dynload)], excludes=list(needs))
    finder.run_script(str(resources / f"{script}.py"))  # step 2: the import closure
    files |= {Path(module.__file__).resolve() for module in finder.modules.values() if module.__file__}
    need_folders = [_package_folder(name) for name in needs]
    files |= _imported_by_a_child([resources, *need_folders], [script, *needs], exercise)  # step 3
    return sorted(p for p in files if p.is_file() and (p.is_relative_to(stdlib) and not p.is_relative_to(stdlib / "site-packages")
                                                      or p.is_relative_to(dynload)))


def _package_folder(name: str) -> Path:
    """The site-packages folder the package ``name`` is imported from here (symbolic links
    resolved), as :func:`~fmus.packaging.cpython.package_folder` finds it."""
    try:
        return Path(package_folder(name)).resolve()
    except RuntimeError as error:
        raise SelfContainedError(str(error)) from error


def compile_bytecode(source: Path, display: str, original: Path | None = None) -> None:
    """Write ``source``'s bytecode beside it (``__pycache__``), as an unchecked-hash ``.pyc``:
    used as it is, whatever the source's time stamp after unzipping (``display`` is the name in
    tracebacks; ``original``: the file ``source`` is a copy of, whose bytecode may be compiled
    already)."""
    target = Path(importlib.util.cache_from_source(str(source)))
    target.parent.mkdir(exist_ok=True)
    target.write_bytes(_bytecode((original or source).resolve(), display))


def needed_libraries(data: bytes) -> list[str]:
    """The shared libraries an ELF image (64-bit, little-endian) names as needed (``DT_NEEDED``),
    read from its dynamic section; [] for what is not such an image."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return []
    phoff, = struct.unpack_from("<Q", data, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", data, 0x36)
    segments = [struct.unpack_from("<IIQQQQ", data, phoff + i * phentsize) for i in range(phnum)]  # type, flags, offset, vaddr, paddr, filesz
    loads = [(vaddr, offset, size) for kind, _, offset, vaddr, _, size in segments if kind == 1]
    dynamic = next(((offset, size) for kind, _, offset, _, _, size in segments if kind == 2), None)
    if dynamic is None:
        return []
    entries = [struct.unpack_from("<qQ", data, dynamic[0] + i) for i in range(0, dynamic[1], 16)]
    table = next((value for tag, value in entries if tag == 5), None)  # DT_STRTAB, a virtual address
    start = next((table - vaddr + offset for vaddr, offset, size in loads if table is not None and vaddr <= table < vaddr + size), None)
    if start is None:
        return []
    return [data[start + value:data.index(b"\0", start + value)].decode() for tag, value in entries if tag == 1]  # DT_NEEDED


def system_libraries(folder: Path) -> list[str]:
    """The libraries the shared objects under ``folder`` need that are not under it themselves:
    what the host's system must have (its C library and the like)."""
    objects = [p for p in folder.rglob("*") if p.is_file() and (p.suffix == ".so" or ".so." in p.name)]
    carried = {p.name for p in objects}
    return sorted({name for p in objects for name in needed_libraries(p.read_bytes())} - carried)


def _copy_library(library: Path, target: Path) -> None:
    """``library`` to ``target``, without its debugging sections when ``strip`` is at hand (the
    dynamic symbols, which the loader and the extension modules use, stay)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(library, target)
    strip = shutil.which("strip")
    if strip and subprocess.run([strip, "--strip-unneeded", str(target)], capture_output=True).returncode != 0:
        shutil.copyfile(library, target)  # an unstrippable library goes in whole


def _copy_package(name: str, site: Path) -> None:
    """The installed package ``name`` (and its wheel's bundled libraries, ``name.libs``) into
    ``site``, without its tests, caches and type stubs; its bytecode compiled beside it."""
    source = _package_folder(name)
    ignore = shutil.ignore_patterns("tests", "__pycache__", "*.pyc", "*.pyi")
    shutil.copytree(source / name, site / name, ignore=ignore)
    if (source / f"{name}.libs").is_dir():
        shutil.copytree(source / f"{name}.libs", site / f"{name}.libs")
    for path in (site / name).rglob("*.py"):
        compile_bytecode(path, str(path.relative_to(site)), source / path.relative_to(site))


def bundle_runtime(resources: Path, script: str, needs: tuple[str, ...], exercise: str = "") -> Path:
    """Put this CPython into ``resources/python`` for the FMU whose resources are ``resources``
    (the module's text says what goes in) and compile the bytecode of the FMU's own files;
    returns the home folder."""
    home = resources / HOME
    stdlib, dynload = _stdlib_folders()
    modules = stdlib_modules(resources, script, needs, exercise)
    for path in resources.rglob("*.py"):  # the FMU's own files, before the runtime's are in
        compile_bytecode(path, str(path.relative_to(resources)))
    library = _shared_library()
    _copy_library(library, home / "lib" / library.name)
    for path in modules:
        relative = Path("lib-dynload") / path.relative_to(dynload) if path.is_relative_to(dynload) else path.relative_to(stdlib)
        target = home / _STDLIB / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
        if target.suffix == ".py":
            compile_bytecode(target, str(relative), path)
    for name in needs:
        _copy_package(name, home / _SITE)
    return home


def self_contained_record(needs: tuple[str, ...], libraries: tuple[str, ...] = ()) -> str:
    """``resources/python-host.txt`` of a self-contained FMU: the bundled CPython, every path
    relative to ``resources/``, and the system's ``libraries`` its binaries need."""
    library = _shared_library()
    lines = [f"library={HOME}/lib/{library.name}", f"soname={library.name}", f"version={_VERSION}", f"home={HOME}",
             f"executable={HOME}/bin/python{_VERSION}", f"modules={','.join(needs)}", f"paths={HOME}/{_SITE}" if needs else "paths=",
             "self_contained=1", f"built_from={sys.base_prefix}", f"system_libraries={','.join(libraries)}"]
    return "\n".join(lines) + "\n"

