"""Before `rpl sweep --dask ADDRESS` hands the address to Dask: is a Dask
scheduler there?

Dask's TCP comm reads the first 8 bytes a peer sends as the length of its
first message and allocates that much, and its handshake waits without a
limit (distributed 2026.11: `Client(address, timeout=5)` still waited 40 s
on a peer that accepted and said nothing).  The final probe found both: a
peer answering "HTTP/1.1 400" made Dask ask for 3.07 EiB (MemoryError,
exit 70), and a silent one hung the sweep.  A scheduler writes its handshake
first, at once, a small message: so the peer is asked here, on a plain
socket with a time limit, and its first 8 bytes must give a handshake's
length -- else one line, exit 2, and Dask is never given the address.
"""

from __future__ import annotations

import ipaddress
import logging
import re
import socket
import struct
import threading
import time

from nsklab.host.batch.spec_values import SweepError

HANDSHAKE_LIMIT = 1 << 20  # bytes: a scheduler's handshake is well under 1 kB
ANSWER_SECONDS = 10.0  # for the connection and the handshake's first bytes


SCHEMES = ("tcp",)  # tls:// needs a Dask security setup rpl does not make (Dask's TypeError: the fifth probe)
ADDRESS_FORM = "give HOST:PORT or tcp://HOST:PORT (the scheduler's address), or local"


def _host_port(address: str) -> tuple[str, int]:
    """(host, port) of a TCP address (tcp://H:P or H:P, [v6]:P); a SweepError for anything that is
    no scheduler address -- the fourth probe: 'tcp://h:abc', 'inproc://x',
    'file:///etc/passwd' were refused in Python's words (ValueError: invalid
    literal for int()), 'ws://h:1' and 'tcp://:1' only after 30 s."""
    text = address.strip()
    scheme = "tcp"
    if "://" in text:
        scheme, text = text.split("://", 1)
    host, sep, port = text.rpartition(":")
    if scheme not in SCHEMES or not sep or not _is_host(host.strip("[]")) or "/" in text or not port.isascii() \
            or not port.isdigit() or not 0 < int(port) < 65536:  # fmt: skip
        raise SweepError(f"--dask {address}: is no scheduler address; {ADDRESS_FORM}")
    return host.strip("[]"), int(port)


_LABEL = re.compile(r"[A-Za-z0-9_](?:[A-Za-z0-9_-]{0,61}[A-Za-z0-9_])?")  # one part of a host name, 1-63 characters


def _is_host(host: str) -> bool:
    """An IP address, or a host name of ASCII labels of 1-63 characters, 253
    in all -- what the resolver takes (the seventh probe: `.:1`, `a..b:1` or
    a 70-character label was the idna codec's UnicodeError, exit 70)."""
    try:
        ipaddress.ip_address(host)
        return True
    except ValueError:
        pass
    name = host[:-1] if host.endswith(".") else host
    return 0 < len(name) <= 253 and all(_LABEL.fullmatch(label) for label in name.split("."))


def check_scheduler(address: str, seconds: float = ANSWER_SECONDS) -> None:
    """A SweepError unless a peer at `address` answers as a Dask scheduler
    begins: its first 8 bytes, within `seconds`, the little-endian length of
    a message of at most HANDSHAKE_LIMIT bytes."""
    place = _host_port(address)
    try:
        peer = socket.create_connection(place, timeout=seconds)
    except TimeoutError:
        raise SweepError(f"--dask {address}: no scheduler answers (no connection within {seconds:g} s)") from None
    except OSError as exc:
        raise SweepError(f"--dask {address}: no scheduler answers ({exc.strerror or type(exc).__name__})") from None
    except UnicodeError:  # the resolver's idna codec, for a name _is_host let through
        raise SweepError(f"--dask {address}: is no scheduler address; {ADDRESS_FORM}") from None
    deadline = time.monotonic() + seconds  # for the whole greeting, not each recv (a peer may drip it)

    def left() -> float:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError
        return remaining

    with peer:
        head = b""
        try:
            while len(head) < 8:
                peer.settimeout(left())
                got = peer.recv(8 - len(head))
                if not got:
                    break
                head += got
        except TimeoutError:
            raise SweepError(f"--dask {address}: no scheduler answers (no greeting within {seconds:g} s of the "
                             "connection; a Dask scheduler greets at once)") from None  # fmt: skip
        except OSError as exc:
            raise SweepError(f"--dask {address}: no scheduler answers ({exc.strerror or type(exc).__name__})") from None
        if len(head) < 8:
            raise SweepError(f"--dask {address}: no scheduler answers (the peer closed the connection without a "
                             "handshake)")  # fmt: skip
        (length,) = struct.unpack("<Q", head)
        if not 0 < length <= HANDSHAKE_LIMIT:
            shown = head.decode("ascii", errors="replace") if head[:4].isascii() else head.hex()
            raise SweepError(f"--dask {address}: the peer there is no Dask scheduler (it began with {shown!r}, "
                             "not a handshake)")  # fmt: skip
        body = 0
        try:
            while body < length:  # the whole handshake comes at once from a scheduler
                peer.settimeout(left())
                got = peer.recv(min(length - body, 1 << 16))
                if not got:
                    break
                body += len(got)
        except (TimeoutError, OSError):
            pass
        if body < length:
            raise SweepError(f"--dask {address}: no scheduler answers (its handshake of {length} bytes did not "
                             f"come within {seconds:g} s)")  # fmt: skip


def connect_client(address: str, seconds: float = 30.0):
    """Dask's Client at `address`, made on a thread of its own and waited for
    at most `seconds`: a peer that greets as a scheduler once (check_scheduler)
    and then says nothing, or something Dask cannot read, is one SweepError,
    never a hang or Dask's own traceback (struct.error, MemoryError, a
    deserialisation failure: the third probe)."""
    from distributed import Client

    outcome: list = []

    def make():
        try:
            outcome.append(Client(address, timeout=seconds))
        except BaseException as exc:  # whatever Dask raises on a peer it cannot talk to
            outcome.append(exc)

    maker = threading.Thread(target=make, name="rpl-dask-connect", daemon=True)
    logging.disable(logging.CRITICAL)  # Dask logs its own traceback for a peer it cannot read: one line here
    try:
        maker.start()
        maker.join(seconds + 5)
    finally:
        logging.disable(logging.NOTSET)
    if not outcome:
        raise SweepError(f"--dask {address}: no scheduler answers (no Dask connection within {seconds:g} s)")
    if isinstance(outcome[0], BaseException):
        exc = outcome[0]
        if isinstance(exc, KeyboardInterrupt):
            raise exc
        if isinstance(exc, MemoryError):  # Dask took a message's length from the peer and could not allocate it
            raise SweepError(f"--dask {address}: no scheduler answers (the peer announced a message too large to "
                             "read: it is no Dask scheduler, or not one this Dask can talk to)") from None  # fmt: skip
        raise SweepError(f"--dask {address}: no scheduler answers ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]})")  # fmt: skip
    return outcome[0]
