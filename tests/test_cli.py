"""The `lab` command line, run as a user runs it: a real process, its output and exit code."""

import subprocess
import sys


def lab(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lab", *args], capture_output=True, text=True, timeout=120
    )


def test_demo_shows_the_board_and_the_composed_oracle_agent():
    result = lab("demo", "--layouts", "200")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[1] == "##########" and sum(line.count("A") for line in lines[1:11]) == 1
    rows = [line.split() for line in lines if line[:5].strip() in {"0.00", "0.50", "1.00"}]
    assert [row[1] for row in rows] == ["beige_square", "purple_circle", "purple_circle"]


def test_mistakes_print_one_line_and_exit_2():
    for args, message in [
        (("demo", "--seed", "x"), "invalid int value: 'x'"),
        (("demo", "--skills", "red_circle", "beige_square"), "unknown task 'red_circle'"),
        (("demo", "--layouts", "0"), "--layouts must be a whole number in 1..100000, got 0"),
        (("fly",), "invalid choice: 'fly'"),
        (("replay",), "give the recording (.rrd) to open"),
        (("replay", "nothing.rrd"), "no such recording file: nothing.rrd"),
        (("report", "/no/such/dir"), "no such recording file or directory"),
        ((), "required: COMMAND"),
    ]:
        result = lab(*args)
        assert result.returncode == 2, (args, result)
        assert result.stderr.count("\n") == 1 and message in result.stderr, result.stderr
        assert "Traceback" not in result.stderr


def test_every_command_has_help():
    result = lab("demo", "--help")
    assert result.returncode == 0 and "--layouts" in result.stdout
