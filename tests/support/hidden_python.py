"""Running a command on this machine as if it had no Python: a private mount namespace
(``unshare --mount``) in which every CPython is hidden, and what a process opened there.

Hidden are the interpreters (``python*`` in the system's program folders, this one's), their
shared libraries (``libpython*``), the standard libraries and site-packages (``/usr/lib/python3*``,
``/usr/local/lib/python3*``), and the prefixes of this Python and its virtualenv (a pyenv root
whole): folders under an empty tmpfs, files under ``/dev/null``. Nothing outside the namespace
changes, and the namespace ends with the command.
"""

from __future__ import annotations

import glob
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

__all__ = ["cpython_places", "hidden", "require_hiding", "opened_files", "traced", "outside"]

_SYSTEM_ROOTS = {"/", "/usr", "/usr/local"}
# What a process may open outside its FMU's folder and still be said to need no Python: the
# dynamic loader's cache, the system's C libraries and OpenSSL's configuration (libcrypto reads
# it when the standard library's _hashlib loads: numpy's random generator imports secrets), the
# time zone, the kernel's files.
_SYSTEM_PREFIXES = ("/etc/ld.so.cache", "/etc/localtime", "/lib/", "/lib64/", "/usr/lib/x86_64-linux-gnu/", "/usr/lib64/",
                    "/usr/lib/ssl/", "/etc/ssl/", "/dev/", "/proc/", "/sys/devices/system/cpu/")


def cpython_places() -> tuple[list[str], list[str]]:
    """The folders and the files that hold a CPython on this machine."""
    folders = set()
    for prefix in {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}:
        if prefix not in _SYSTEM_ROOTS:
            root = prefix.split("/.pyenv/")[0] + "/.pyenv" if "/.pyenv/" in prefix else prefix
            folders.add(str(Path(root).resolve()))
    for pattern in ("/usr/lib/python3*", "/usr/local/lib/python3*", "/usr/lib64/python3*", "/opt/python*"):
        folders |= {path for path in glob.glob(pattern) if Path(path).is_dir() and not Path(path).is_symlink()}
    files = set()
    for pattern in ("/usr/bin/python*", "/usr/local/bin/python*", "/bin/python*", "/usr/lib/*/libpython*", "/usr/lib/libpython*",
                    "/usr/local/lib/libpython*", "/usr/lib64/libpython*"):
        files |= {str(Path(path).resolve()) for path in glob.glob(pattern) if Path(path).exists()}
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
