"""docs/python.md's examples run as doctests: the public API does what the page says.

They run in a folder holding ``MyController.fmu`` (a copy of our thesis law's FMU, as the
README-command test makes it), with the session's FMUs."""

from __future__ import annotations

import doctest
import re
import shutil
from pathlib import Path

import cosim

PAGE = Path(__file__).resolve().parents[2] / "docs" / "python.md"


def examples() -> str:
    """The page's ``python`` blocks that are doctests, one after the other (one namespace, as a reader's session)."""
    return "\n".join(block for block in re.findall(r"^```python\n(.*?)^```", PAGE.read_text(), flags=re.S | re.M)
                     if block.lstrip().startswith(">>>"))


def test_the_python_pages_examples_run_as_shown(built_fmus, tmp_path, monkeypatch):
    build = next(iter(built_fmus.values())).parent
    monkeypatch.setenv("HOPPER_COSIM_BUILD_DIR", str(build))
    monkeypatch.chdir(tmp_path)
    shutil.copy(build / "ForceController.fmu", tmp_path / "MyController.fmu")
    text = examples()
    assert text.count(">>>") >= 15
    test = doctest.DocTestParser().get_doctest(text, {}, PAGE.name, str(PAGE), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    outcome = runner.summarize(verbose=False)
    assert outcome.failed == 0 and outcome.attempted == text.count(">>>")


def test_the_public_api_is_what_the_page_shows():
    shown = set(re.findall(r"from cosim import ([\w, ]+)", examples()))
    names = {name.strip() for line in shown for name in line.split(",")}
    assert names <= set(cosim.__all__)
    for name in cosim.__all__:
        assert getattr(cosim, name) is not None
