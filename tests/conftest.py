"""Shared test setup."""

import os
import signal
import subprocess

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


@pytest.fixture(scope="session", autouse=True)
def truth_cache(tmp_path_factory):
    """Keep the truths the tests compute out of the user's cache (~/.cache/composition-lab):
    in one directory for the session, which the tests' `lab` children inherit."""
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("cache"))


STOPPED = (130, -signal.SIGINT)
"""How a `lab` child stopped by Ctrl-C may exit: 130, or killed by SIGINT (which a shell also
reports as 130). CPython 3.11 ends the process by SIGINT, whatever exit status it asked for,
once a KeyboardInterrupt went through code run by `exec` (a dataclass or namedtuple being made
when the signal came), even though the lab caught it and said "stopped"."""


@pytest.fixture(scope="session")
def rerun_env(tmp_path_factory) -> dict[str, str]:
    """The environment of a test's `lab` and Rerun children: no display, unbuffered output,
    and Rerun's config and data (analytics off) in a temporary home, not the user's."""
    from lab.record.viewer import rerun_binary

    home = tmp_path_factory.mktemp("rerun-home")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(
        XDG_CONFIG_HOME=str(home / "config"), XDG_DATA_HOME=str(home / "data"), PYTHONUNBUFFERED="1"
    )
    subprocess.run(
        [str(rerun_binary()), "analytics", "disable"], env=env, check=True, capture_output=True
    )
    return env
