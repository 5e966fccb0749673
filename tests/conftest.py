"""Shared test setup."""

import signal

import pytest


@pytest.fixture(scope="session", autouse=True)
def children_hear_ctrl_c():
    """Let the Ctrl-C (SIGINT) tests reach their child processes.

    A shell starts a background job with SIGINT ignored, and children inherit an ignored signal
    (a handler is reset at exec, an ignore is not): the tests' `lab` children would never see
    the SIGINT the tests send. A handler here makes them start with the default again.
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
