"""Running a command on this machine as if it had no Python: a private mount namespace
(``unshare --mount``) in which every CPython is hidden, and what a process opened there.

Hidden are every CPython program and shared library on the file system (``python3``,
``python3.N``, ``libpython3*``: found by walking it), the standard libraries and site-packages
(``/usr/lib/python3*``, ``/usr/local/lib/python3*``), and the prefixes of this Python and its
virtualenv (a pyenv root whole): folders under an empty tmpfs, files under ``/dev/null``. Nothing outside the namespace
changes, and the namespace ends with the command.
"""

from __future__ import annotations

import functools
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

__all__ = ["cpython_places", "hidden", "require_hiding", "opened_files", "traced", "outside", "CPYTHON_SCAN"]

# A shell command that lists what :func:`cpython_places` looks for, run inside the namespace to
# check that nothing of it is left (the temporary folder, with the FMUs, left out).
CPYTHON_SCAN = ("find / \\( -path /proc -o -path /sys -o -path /dev -o -path /run -o -path {temp} \\) -prune -o -type f -size +0 "
                "-regextype posix-extended -regex '.*/(python3(\\.[0-9]+)?|libpython3.*\\.so.*)' -print")

_SYSTEM_ROOTS = {"/", "/usr", "/usr/local"}
# What a process may open outside its FMU's folder and still be said to need no Python: the
# dynamic loader's cache, the system's C libraries and OpenSSL's configuration (libcrypto reads
# it when the standard library's _hashlib loads: numpy's random generator imports secrets), the
# time zone, the kernel's files.
_SYSTEM_PREFIXES = ("/etc/ld.so.cache", "/etc/localtime", "/lib/", "/lib64/", "/usr/lib/x86_64-linux-gnu/", "/usr/lib64/",
                    "/usr/lib/ssl/", "/etc/ssl/", "/dev/", "/proc/", "/sys/devices/system/cpu/")


# A CPython's program or shared library, by name: python3, python3.11, libpython3.11.so.1.0.
_CPYTHON_FILE = re.compile(r"^(python3(\.\d+)?|libpython3.*\.so.*)$")


def _scan(root: str, skip: tuple[str, ...]) -> list[str]:
    """Every regular, non-empty file under ``root`` named as a CPython's program or library
    (:data:`_CPYTHON_FILE`), ``skip`` (and the kernel's and devices' folders) left out."""
    found = []
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = [name for name in subfolders if not os.path.join(folder, name).startswith(skip)]
        for name in files:
            path = os.path.join(folder, name)
            if _CPYTHON_FILE.match(name) and not os.path.islink(path) and os.path.isfile(path) and os.path.getsize(path) > 0:
                found.append(path)
    return found


@functools.cache
def cpython_places() -> tuple[list[str], list[str]]:
    """The folders and the files that hold a CPython on this machine: the prefixes of this
    Python and its virtualenv (a pyenv root whole), the standard libraries and site-packages of
    the system's, and every CPython program and shared library found on the file system (the
    temporary folder left out: there the tests unpack the FMUs that carry one)."""
    folders = set()
    for prefix in {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}:
        if prefix not in _SYSTEM_ROOTS:
            root = prefix.split("/.pyenv/")[0] + "/.pyenv" if "/.pyenv/" in prefix else prefix
            folders.add(str(Path(root).resolve()))
    for pattern in ("/usr/lib/python3*", "/usr/local/lib/python3*", "/usr/lib64/python3*", "/opt/python*", "/root/.pyenv",
                    str(Path.home() / ".pyenv")):
        folders |= {str(Path(path).resolve()) for path in glob.glob(pattern) if Path(path).is_dir() and not Path(path).is_symlink()}
    folders = {f for f in folders if not any(f.startswith(other + "/") for other in folders)}
    skip = ("/proc", "/sys", "/dev", "/run", tempfile.gettempdir(), *folders)
    files = {str(Path(path).resolve()) for path in _scan("/", skip)}
    for path in files:  # a CPython found in PREFIX/bin or PREFIX/lib: its standard library too
        prefix = Path(path).parent.parent
        folders |= {str(Path(found).resolve()) for found in glob.glob(str(prefix / "lib" / "python3*")) if Path(found).is_dir()}
    folders = {f for f in folders if not any(f.startswith(other + "/") for other in folders)}
    files = {path for path in files if not any(path.startswith(folder + "/") for folder in folders)}
    return sorted(folders), sorted(files)


def hidden(command: list[str]) -> list[str]:
    """``command`` run in a private mount namespace with every CPython hidden."""
    folders, files = cpython_places()
    mounts = [f"mount -t tmpfs hopper-no-python {shlex.quote(folder)}" for folder in folders]
    mounts += [f"mount --bind /dev/null {shlex.quote(file)}" for file in files]
    script = " && ".join([*mounts, 'exec "$@"'])
    return ["unshare", "--mount", "--propagation", "private", "/bin/sh", "-c", script, "hide-python", *command]


def require_hiding(folder: Path) -> None:
    """Skip the calling test, with the reason, where a private mount namespace cannot be made
    here, and fail it if ``folder`` (where its FMUs are unpacked) would be hidden too."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare here (util-linux) to hide every CPython in a private mount namespace")
    done = subprocess.run(hidden(["/bin/true"]), capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"a private mount namespace is not permitted here (unshare --mount, as root): {done.stderr.strip()}")
    resolved = str(folder.resolve())
    assert not any(resolved.startswith(place + "/") for place in cpython_places()[0]), (resolved, cpython_places()[0])


def traced(command: list[str], log: Path) -> list[str]:
    """``command`` under strace, every file it opens successfully (its threads and children too) written to ``log``."""
    return ["strace", "-f", "-qq", "-z", "-e", "trace=open,openat,openat2", "-o", str(log), *command]


def opened_files(log: Path) -> set[str]:
    """The files a :func:`traced` command opened."""
    pattern = re.compile(r'open(?:at2?)?\((?:[A-Z_]+|\d+), "((?:[^"\\]|\\.)*)"|open\("((?:[^"\\]|\\.)*)"')
    found = set()
    for line in log.read_text().splitlines():
        match = pattern.search(line)
        if match:
            found.add(match.group(1) or match.group(2))
    return found


def outside(opened: set[str], *folders: Path) -> list[str]:
    """What of ``opened`` is neither in ``folders`` nor a system C library (and so would be a
    Python of the machine's, or anything else the FMU should not need); a file with "python" in
    its name counts even in a system folder."""
    inside = tuple(f"{folder.resolve()}/" for folder in folders)
    return sorted(path for path in opened
                  if not path.startswith(inside) and (not path.startswith(_SYSTEM_PREFIXES) or "python" in path.lower()))
