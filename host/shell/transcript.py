"""The shell's messages as plain lines, for a standard output that is no
terminal (``rpl shell < cmds.txt > log.txt``, or piped into grep).

The full-screen display keeps the last messages in a pane: drawn into a file
or a pipe, a line that scrolled out of the pane between two redraws was never
written (the final probe: 40 piped lines gave the answers of the last 3).
Here every message the shell adds goes out once, in order, on a writer
thread -- the ticking thread only appends to a bounded queue, so a reader that
stops reading never holds up a tick; past MAX_QUEUED unwritten lines the
oldest are dropped and the count of them said where they were."""

from __future__ import annotations

import sys
import threading
from collections import deque

MAX_QUEUED = 10_000  # lines waiting to be written, at most


class Transcript:
    """Lines added from any thread, written to `stream` by one daemon thread."""

    def __init__(self, stream):
        self.stream = stream
        self._lines: deque[str] = deque()
        self._dropped = 0
        self._ready = threading.Condition()
        self._closed = False
        self._broken = False
        self.failure: BaseException | None = None  # why the output could not be written
        self._thread = threading.Thread(target=self._write_all, name="rpl-transcript", daemon=True)
        self._thread.start()

    def add(self, line: str) -> None:
        with self._ready:
            if self._closed or self._broken:
                return
            if len(self._lines) >= MAX_QUEUED:
                self._lines.popleft()
                self._dropped += 1
            self._lines.append(line)
            self._ready.notify()

    def _write_all(self) -> None:
        while True:
            with self._ready:
                while not self._lines and not self._closed:
                    self._ready.wait()
                if not self._lines and self._closed:
                    return
                lines, dropped = list(self._lines), self._dropped
                self._lines.clear()
                self._dropped = 0
            text = (f"({dropped} earlier lines not written: the output was not read)\n" if dropped else "") + \
                "".join(line + "\n" for line in lines)  # fmt: skip
            try:
                self.stream.write(text)
                self.stream.flush()
            except BaseException:  # noqa: BLE001 -- the reader went away (a closed pipe, a full disk: the project's
                # StreamLost): the session goes on; its last line (rpl's own write) says it with its exit status
                with self._ready:
                    self._broken = True
                    self.failure = sys.exc_info()[1]  # raised again by the session's end, on the main thread
                    self._lines.clear()
                return

    def close(self, timeout: float = 5.0) -> None:
        """Write what is queued (waiting at most `timeout` s), then stop."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        self._thread.join(timeout)
