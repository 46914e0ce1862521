"""The CLI as the user meets it, for the edge tests: `rpl ARGS` in a
subprocess with a timeout (a hang fails the test), and the one-line rule of
a refusal."""

import subprocess
import sys


def rpl(*args, cwd, timeout=180, env=None) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``rpl ARGS`` run in `cwd`."""
    done = subprocess.run([sys.executable, "-m", "nsklab.host.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)  # fmt: skip
    return done.returncode, done.stdout, done.stderr


def one_line(err: str) -> str:
    """The one line of a refusal on standard error (a progress bar's
    carriage-return lines and blank lines aside); no traceback, no internal
    error."""
    assert "Traceback" not in err and "internal error" not in err, err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("\r")]
    assert len(lines) == 1 and lines[0].startswith("rpl: "), err
    return lines[0]
