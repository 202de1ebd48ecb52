"""The toolchain under the builds and the runs: compiling and writing whole or not at all."""

from __future__ import annotations

import os
import stat

import pytest

from toolchain.atomic import replace_atomically, write_atomically
from toolchain.compiler import CompilationError, c_compiler, compile_c

needs_compiler = pytest.mark.skipif(c_compiler() is None, reason="no C compiler on this machine")


@needs_compiler
def test_compile_c_makes_the_target_and_nothing_else(tmp_path):
    source = tmp_path / "ok.c"
    source.write_text("int main(void) { return 7; }\n")
    target = compile_c([source], tmp_path / "bin" / "ok")
    assert os.access(target, os.X_OK)
    assert sorted(p.name for p in target.parent.iterdir()) == ["ok"]


@needs_compiler
def test_a_failed_compilation_leaves_no_part_file_and_keeps_the_old_target(tmp_path):
    source = tmp_path / "broken.c"
    source.write_text("int main(void) { return }\n")
    target = tmp_path / "out" / "broken"
    target.parent.mkdir()
    target.write_text("the previous build")
    with pytest.raises(CompilationError, match=r"compiling the test program failed:\n.*broken\.c"):
        compile_c([source], target, what="the test program")
    assert sorted(p.name for p in target.parent.iterdir()) == ["broken"]
    assert target.read_text() == "the previous build"


def test_a_compiler_that_writes_half_a_file_then_fails_leaves_nothing(tmp_path, monkeypatch):
    # gcc can leave a partial output behind (a linker killed half-way); what it wrote must go.
    fake = tmp_path / "fakecc"
    fake.write_text('#!/bin/sh\nwhile [ "$1" != "-o" ]; do shift; done\necho half > "$2"\necho "ld: killed" >&2\nexit 1\n')
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("CC", str(fake))
    with pytest.raises(CompilationError, match="ld: killed"):
        compile_c([tmp_path / "x.c"], tmp_path / "lib" / "x.so")
    assert list((tmp_path / "lib").iterdir()) == []


def test_no_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr("toolchain.compiler.c_compiler", lambda: None)
    with pytest.raises(CompilationError, match="no C compiler found to build the loader"):
        compile_c([tmp_path / "x.c"], tmp_path / "x", what="the loader")


def test_an_interrupted_write_leaves_the_old_file_and_no_part_file(tmp_path):
    target = write_atomically(tmp_path / "r.csv", "old\n")

    def half(stream):
        stream.write(b"new, half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replace_atomically(target, half)
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]


def test_written_files_get_the_umask_mode_not_mkstemps(tmp_path):
    previous = os.umask(0o022)
    try:
        path = write_atomically(tmp_path / "f.bin", b"\x00\x01")
    finally:
        os.umask(previous)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
