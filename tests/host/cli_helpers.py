"""The CLI as the user meets it, for the edge tests: `rpl ARGS` in a
subprocess with a timeout (a hang fails the test), the one-line rule of a
refusal, a copy of an upload set, and a folder that refuses new files."""

import errno
import os
import subprocess
import sys
import tempfile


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


def copy_set(src, dst):
    """The regular files of folder `src` copied into the new folder `dst`; returns `dst`."""
    dst.mkdir()
    for p in src.iterdir():
        if p.is_file():
            (dst / p.name).write_bytes(p.read_bytes())
    return dst


def read_only(monkeypatch, folder):
    """Creating a file in `folder` fails with EROFS, as on a read-only mount (root ignores chmod)."""
    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and os.path.abspath(dir).startswith(os.fspath(folder)):
            raise OSError(errno.EROFS, "Read-only file system", os.fspath(dir))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
