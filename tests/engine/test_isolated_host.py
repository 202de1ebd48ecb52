"""The isolated host's loop, run in a thread of this process on one end of a pipe.

An isolated component's child process runs ``serve``; here the test is the master's side of the
pipe and speaks its protocol directly: each answer must be what the component in process gives,
and each failure must cross back as the error it was.
"""

from __future__ import annotations

import threading
from multiprocessing import Pipe

import pytest
from support.c_test_fmus import build_faulty_fmu

from cosim.errors import ComponentError, SystemDescriptionError, TerminationRequested
from cosim.fmi.isolated_host import decode_error, encode_error, serve


@pytest.mark.parametrize("error", [
    ComponentError("plant", "doStep", 0.25, "status 3", 3, ["[error] too far"]),
    TerminationRequested("ctl", 0.5, 2, ["[info] done"], True),
    SystemDescriptionError(["one problem", "another"]),
])
def test_an_error_crosses_the_pipe_as_it_was(error):
    back = decode_error(encode_error(error))
    assert type(back) is type(error) and str(back) == str(error)
    if isinstance(error, ComponentError):
        assert (back.instance, back.call, back.time, back.status, back.detail, back.log) == (
            error.instance, error.call, error.time, error.status, error.detail, error.log)
    if isinstance(error, TerminationRequested):
        assert back.completed is True
    if isinstance(error, SystemDescriptionError):
        assert back.problems == ["one problem", "another"]


def test_any_other_error_crosses_as_its_class_and_text():
    back = decode_error(encode_error(KeyError("vector")))
    assert type(back) is RuntimeError and str(back) == "KeyError: 'vector'"


def hosted(fmu):
    """(ask, thread, close) for ``fmu`` served in a thread."""
    ours, theirs = Pipe()
    thread = threading.Thread(target=serve, args=(theirs, "c", str(fmu)), daemon=True)
    thread.start()

    def ask(operation, *arguments):
        ours.send((operation, arguments))
        return ours.recv()

    return ask, thread, ours.close


def test_states_are_saved_restored_and_discarded_through_the_host(built_fmus):
    ask, thread, close = hosted(built_fmus["HopperPlant"])
    try:
        for request in (("instantiate",), ("reader", 1, ["body_height", "touchdown_count"]), ("setup", 0.0, 1.0),
                        ("exit_initialization",)):
            assert ask(*request) == (True, None)
        ok, saved = ask("save_state")
        assert ok and isinstance(saved, int)
        first = [ask("do_step", 0.001 * i, 0.001)[1][1][1] for i in range(300)]  # through a touchdown
        assert first[-1][1] == 1
        assert ask("restore_state", saved) == (True, None)
        again = [ask("do_step", 0.001 * i, 0.001)[1][1][1] for i in range(300)]
        assert again == first
        assert ask("discard_state", saved) == (True, None)
        ok, error = ask("restore_state", saved)
        assert not ok and decode_error(error).args == (f"KeyError: {saved}",)
        assert ask("free") == (True, None)
    finally:
        close()
        thread.join(5)


@pytest.fixture
def host(tmp_path):
    """(ask, thread): ``ask(operation, *arguments)`` sends a request and returns the answer."""
    fmu = build_faulty_fmu(2, tmp_path)
    ours, theirs = Pipe()
    thread = threading.Thread(target=serve, args=(theirs, "faulty", str(fmu)), daemon=True)
    thread.start()

    def ask(operation, *arguments, answer=True):
        ours.send((operation, arguments))
        return ours.recv() if answer else None

    yield ask, thread
    ours.close()
    thread.join(5)
    assert not thread.is_alive()


def test_the_host_answers_each_request_as_the_component_would(host):
    ask, thread = host
    assert ask("instantiate") == (True, None)
    assert ask("writer", 1, ["fail_at"]) == (True, None)
    assert ask("write", 1, [0.25], answer=False) is None  # writes are not answered
    assert ask("reader", 2, ["counter", "fail_at"]) == (True, None)
    assert ask("setup", 0.0, 1.0) == (True, None)
    assert ask("exit_initialization") == (True, None)
    assert ask("read", 2) == (True, [0.0, 0.25])
    assert ask("do_step", 0.0, 0.1) == (True, (0, {2: [1.0, 0.25]}))
    assert ask("do_step", 0.1, 0.1) == (True, (0, {2: [2.0, 0.25]}))
    ok, error = ask("teleport")
    assert not ok and decode_error(error).args == ("ValueError: isolated host: no operation 'teleport'",)
    assert ask("free") == (True, None)
    thread.join(5)
    assert not thread.is_alive()  # free ends the loop


def test_a_failed_write_is_answered_with_the_next_request(host):
    ask, _ = host
    ask("instantiate")
    ask("writer", 1, ["fail_at"])
    ask("write", 1, ["not a number"], answer=False)
    ok, error = ask("setup", 0.0, 1.0)
    assert not ok and decode_error(error).args[0].startswith("TypeError")
    assert ask("setup", 0.0, 1.0) == (True, None)  # told once


def test_a_failing_call_comes_back_as_its_component_error(host):
    ask, _ = host
    ask("instantiate")
    ok, error = ask("read", 7)
    assert not ok and decode_error(error).args == ("KeyError: 7",)
    ok, error = ask("save_state")  # the FMU declares no state: its fmi2GetFMUstate fails
    failure = decode_error(error)
    assert not ok and isinstance(failure, ComponentError)
    assert (failure.instance, failure.call, failure.time, failure.status) == ("faulty", "getFMUstate", 0.0, 3)
    assert ask("log_messages")[0] and ask("default_tolerance") == (True, None)


def test_the_host_frees_its_fmu_when_the_master_goes_away(host):
    ask, thread = host
    ask("instantiate")
    # The fixture closes the master's end; the loop must free the FMU and return (checked there).


def test_text_outputs_cross_the_pipe(tmp_path):
    from support.c_test_fmus import build_types_fmu

    ask, thread, close = hosted(build_types_fmu(3, tmp_path))
    try:
        assert ask("instantiate") == (True, None)
        assert ask("text_reader", 1, ["String_out", "Binary_out"]) == (True, None)
        assert ask("setup", 0.0, 1.0) == (True, None) and ask("exit_initialization") == (True, None)
        ok, (status, readings) = ask("do_step", 0.0, 0.1)
        assert ok and status == 0 and readings == {1: ['label/in, "quoted"#1', "0c0b0a"]}
        assert ask("free") == (True, None)
    finally:
        close()
        thread.join(5)
