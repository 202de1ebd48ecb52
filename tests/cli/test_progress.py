"""Progress of many runs, on a terminal and in a log."""

import io
from types import SimpleNamespace

from cosim.cli.progress import TaskProgress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_line_is_redrawn_with_done_left_and_failures():
    stream = Terminal()
    progress = TaskProgress("sweep", stream)
    progress(1, 3, SimpleNamespace(error=None))
    progress._last = float("-inf")  # as if a tenth of a second had passed
    progress(2, 3, SimpleNamespace(error="plant: doStep failed"))
    progress(3, 3, SimpleNamespace(error=None))
    text = stream.getvalue()
    assert text.startswith("\rsweep: 1/3 runs") and "estimating the time left" in text.split("\r")[1]
    assert "s left" in text.split("\r")[2]  # from the pace of finished runs, once two have finished
    assert "\rsweep: 2/3 runs" in text and "1 failed" in text
    assert text.endswith("1 failed\033[K\n") and "3/3 runs" in text and text.count("\n") == 1


def test_in_a_log_a_plain_line_now_and_then_and_one_at_the_end():
    stream = io.StringIO()
    progress = TaskProgress("sweep", stream, every=3600.0)
    for done in range(1, 101):
        progress(done, 100, None)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("sweep: 1/100 runs") and lines[1].startswith("sweep: 100/100 runs")
    progress(1, 5, None)  # a second map starts afresh
    assert stream.getvalue().splitlines()[-1].startswith("sweep: 1/5 runs")
