"""How the graphcal process ends (graphcal/app/exiting.py): at once, but with its exit work done.

Each case runs a fresh interpreter: the exit code, the output still buffered, the ``atexit`` functions and the
non-daemon threads are what an ordinary interpreter exit would give.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _env() -> dict:
    env = dict(os.environ)
    env.pop("PYTHONUNBUFFERED", None)  # stdout buffered, as a user's shell has it
    env["PYTHONPATH"] = str(REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _python(code: str, tmp_path: Path, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path, env=_env(), text=True,
                          capture_output=True, timeout=120, **kwargs)  # fmt: skip


def test_exit_work_is_done_before_the_process_ends(tmp_path):
    proc = _python(
        """
        import atexit, sys, threading, time
        from pathlib import Path
        from graphcal.app.exiting import end_process

        atexit.register(lambda: Path("atexit.txt").write_text("ran"))
        def late():
            time.sleep(0.3)
            Path("thread.txt").write_text("done")
        threading.Thread(target=late).start()  # not a daemon: the process waits for it
        sys.stdout.write("buffered, not yet flushed")
        sys.stderr.write("and on stderr")
        end_process(6)
        """,
        tmp_path,
    )
    assert proc.returncode == 6, proc.stderr
    assert proc.stdout == "buffered, not yet flushed" and proc.stderr == "and on stderr"
    assert (tmp_path / "atexit.txt").read_text() == "ran"
    assert (tmp_path / "thread.txt").read_text() == "done"


def test_a_closed_stdout_at_the_end_exits_141(tmp_path):
    code = textwrap.dedent(
        """
        import sys, time
        from graphcal.app.exiting import end_process
        time.sleep(1.0)  # the reader has gone meanwhile
        sys.stdout.write("x" * 100)  # buffered: written by the final flush
        end_process(0)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)  # fmt: skip
    time.sleep(0.2)
    proc.stdout.close()  # the reader goes away (as `| head` does)
    assert proc.wait(timeout=120) == 141
    assert proc.stderr.read() == b""  # quietly: no "Exception ignored" traceback
    proc.stderr.close()


def test_the_command_keeps_its_exit_codes_and_output(tmp_path):
    run = lambda *argv: subprocess.run([sys.executable, "-m", "graphcal", *argv], cwd=tmp_path, env=_env(),  # noqa: E731
                                       text=True, capture_output=True, timeout=120)  # fmt: skip
    version = run("--version")
    assert version.returncode == 0 and version.stdout.strip()
    missing = run("calibrate", str(tmp_path / "no-such-folder"), "--quiet")
    assert missing.returncode == 2 and "no such data-set folder" in missing.stderr
    converted = run("convert", "--halcon", "0.1", "0.2", "0.3", "10", "20", "30", "0", "--json")
    assert converted.returncode == 0 and converted.stdout.strip().startswith("{")


def test_a_thread_listed_before_it_ran_is_not_waited_for(tmp_path):
    # A Ctrl-C inside Thread.start() (the gtsam mapping thread's, early in `graphcal calibrate`) leaves the thread
    # listed but never started: join() would raise "cannot join thread before it is started" (a review saw that
    # traceback, exit 1). Here the thread is listed as start() lists it before the thread runs.
    proc = _python(
        """
        import sys, threading
        from graphcal.app.exiting import end_process

        never = threading.Thread(target=lambda: None)
        threading._limbo[never] = never
        print("done")
        end_process(6)
        """,
        tmp_path,
    )
    assert (proc.returncode, proc.stdout, proc.stderr) == (6, "done\n", "")


def test_a_ctrl_c_before_main_handles_its_own_ends_as_interrupted(tmp_path):
    # A Ctrl-C in the program's first tenth of a second (before main()'s own handling) gave a KeyboardInterrupt
    # traceback (a review: 30 of 40 early Ctrl-C's). Here the parser's construction is interrupted.
    proc = _python(
        """
        from graphcal import cli

        def interrupted(*args, **kwargs):
            raise KeyboardInterrupt
        cli.build_parser = interrupted
        cli.sys.argv = ["graphcal", "--version"]
        cli.command()
        """,
        tmp_path,
    )
    assert (proc.returncode, proc.stdout, proc.stderr) == (130, "", "\ngraphcal: error: interrupted\n")
