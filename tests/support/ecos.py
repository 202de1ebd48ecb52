"""ecos for the tests: ecospy in process and the ecos command line, with Intel TBB from PyPI.

ecospy's library (``libecosc.so``) and its ``ecos`` program both need ``libtbb.so.12``, and
neither has a RUNPATH to find it. The test extra installs the ``tbb`` wheel, which puts that
library in the environment's own ``lib`` folder (``sys.prefix/lib``, the wheel's data scheme).
So nothing is needed from apt:

- in process, :func:`import_ecospy` loads the library globally before ecospy imports, and the
  dynamic loader then resolves ecospy's dependency to it;
- :func:`ecos_cli` copies the program with its execute bits (the wheel drops them) and the
  library into one folder; :func:`ecos_environment` points the loader at that folder.

A system TBB (Debian's ``libtbb12``) works as well: where the wheel is absent the loader looks in
the usual places.
"""

from __future__ import annotations

import ctypes
import shutil
import stat
import sysconfig
from pathlib import Path

import pytest

__all__ = ["TBB", "tbb_library", "import_ecospy", "ecos_cli", "ecos_environment"]

TBB = "libtbb.so.12"
_INSTALL = "install the test extra (pip install \".[test]\"), which brings ecospy and the tbb wheel that ships libtbb.so.12"


def tbb_library() -> Path | None:
    """``libtbb.so.12`` as the tbb wheel installed it into this environment, or None."""
    candidate = Path(sysconfig.get_paths()["data"]) / "lib" / TBB
    return candidate if candidate.exists() else None


def import_ecospy():
    """ecospy, imported after this environment's TBB is loaded; the calling test is skipped,
    with what to install, where ecospy cannot load."""
    library = tbb_library()
    if library is not None:
        ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
    try:
        import ecospy
    except (ImportError, OSError) as error:  # a missing libtbb surfaces as an OSError of the loader
        pytest.skip(f"ecospy cannot load ({error}); {_INSTALL}")
    return ecospy


def ecos_cli(folder: Path) -> Path:
    """The ecos command line of the ecospy wheel, copied into ``folder`` with its execute bits
    and this environment's TBB beside it; run it with :func:`ecos_environment` of ``folder``."""
    ecospy = import_ecospy()
    binaries = Path(ecospy.__file__).parent / "binaries"
    for name in ("ecos", "proxyfmu", "libecosc.so"):
        shutil.copy2(binaries / name, folder / name)
        (folder / name).chmod((folder / name).stat().st_mode | stat.S_IXUSR)
    library = tbb_library()
    if library is not None:
        shutil.copy2(library, folder / TBB)
    return folder / "ecos"


def ecos_environment(folder: Path, environment: dict[str, str]) -> dict[str, str]:
    """``environment`` with the dynamic loader pointed at the folder :func:`ecos_cli` filled."""
    return {**environment, "LD_LIBRARY_PATH": str(folder)}
