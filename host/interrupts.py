"""Ctrl-C held over the imports of C extensions.

A SIGINT that lands while Python imports a C extension (numpy, scipy,
matplotlib's, Dask's) can be swallowed by the extension's own C code and
come back as an ImportError with no trace of the interrupt (numpy:
'PyCapsule_Import could not import module "datetime"'), which `rpl` would
report as a missing package or an internal error.  Under held_sigint() a
Ctrl-C is only noted, and raised as KeyboardInterrupt the moment the hold
ends -- in Python code the command's own guard covers ("rpl: interrupted",
exit 130).  The longest hold is the command line's first import, about
0.3 s.  (A handler, not a signal mask: a mask holds for one thread only,
and a process's Ctrl-C goes to any thread that does not block it.)
"""

import contextlib
import signal
import threading


@contextlib.contextmanager
def held_sigint():
    """A Ctrl-C during the block noted, not raised; as the block ends the
    earlier SIGINT handler is back and gets it (Python's default raises
    KeyboardInterrupt, an outer hold notes it: holds nest).  Outside the
    main thread, where no handler can be set, nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    earlier = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, earlier)
        if caught:
            _deliver(earlier)


def _deliver(handler) -> None:
    """A Ctrl-C noted under a hold, given to the handler it displaced."""
    if callable(handler):
        handler(signal.SIGINT, None)
    elif handler != signal.SIG_IGN:  # SIG_DFL, or one set outside Python: Python's own answer
        raise KeyboardInterrupt


def release_sigint() -> None:
    """SIGINT unblocked (the console command `rpl` starts the entry with it
    blocked: host/launcher/rpl); a Ctrl-C pending since then is raised here."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def pyplot():
    """matplotlib.pyplot on the Agg back end (figures are rendered to PNG in
    memory), imported with SIGINT held."""
    with held_sigint():
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    return plt
