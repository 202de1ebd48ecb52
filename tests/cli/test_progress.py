"""The progress bar: drawn on a terminal after the delay, silent otherwise."""

import io

from cosim.cli.progress import ProgressBar


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_drawn_on_a_terminal_and_ended_with_a_newline():
    stream = Terminal()
    bar = ProgressBar("soft", stream=stream, delay=0.0)
    bar(0.5)
    bar(1.0)
    bar.close()
    text = stream.getvalue()
    assert "\rsoft [" in text and "100.0 %" in text and text.endswith("\n")


def test_silent_when_not_a_terminal_or_before_the_delay():
    pipe = io.StringIO()
    bar = ProgressBar("soft", stream=pipe, delay=0.0)
    bar(0.5)
    bar.close()
    assert pipe.getvalue() == ""
    stream = Terminal()
    bar = ProgressBar("soft", stream=stream, delay=60.0)
    bar(0.9)
    bar.close()
    assert stream.getvalue() == ""
