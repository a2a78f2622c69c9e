"""Worker processes and dask clusters, shared by the joint scheme's hover candidates
(:mod:`tpc.joint`), the segment method's red-black schedule (:mod:`tpc.algorithms.segments`) and
the sweeps (:mod:`tpc.sweep`): how local workers are started, and a check that an address is a
dask scheduler before distributed waits on it. Imports no other tpc module but the errors."""

from __future__ import annotations

import multiprocessing
import socket

from tpc.errors import TPCError

#: seconds to wait for a scheduler's TCP connection and its first dask frame.
CONNECT_TIMEOUT_S = 10.0


class SchedulerError(TPCError, ValueError):
    """An address is malformed, unreachable, silent or not a dask scheduler (one line)."""


def start_method(record: bool) -> str | None:
    """"fork" (cheap), except while a recording is open: its Rerun sink runs threads of its own,
    and forking then can copy a lock another thread holds and hang the child (seen once in a
    fresh-clone `make test`), so a single-threaded fork server starts the workers instead. (NumPy's
    OpenBLAS threads are fork-safe: OpenBLAS registers fork handlers.) None: the platform default."""
    methods = multiprocessing.get_all_start_methods()
    if not record and "fork" in methods:
        return "fork"
    return "forkserver" if "forkserver" in methods else None


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def probe_scheduler(address: str, timeout_s: float | None = None, *, what: str = "option '--scheduler'") -> None:
    """Check that ``address`` is a dask scheduler before handing it to distributed, whose client
    waits forever on a listener that never answers and allocates whatever an HTTP server's first
    bytes read as a frame length. For tcp://: connect, then read the scheduler's first frame
    header (dask speaks first, a little-endian uint64 byte count); tls://: connect only.
    :class:`SchedulerError` (one line; ``what`` names the option or setting) if it is malformed, unreachable, silent or not dask."""
    from distributed.comm import parse_address, parse_host_port

    timeout_s = CONNECT_TIMEOUT_S if timeout_s is None else timeout_s
    try:
        scheme, loc = parse_address(address)
        host, port = parse_host_port(loc) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as exc:
        raise SchedulerError(f"{what} = {address!r}: not a scheduler address like "
                         f"tcp://HOST:PORT ({_one_line(str(exc))})") from None
    if scheme not in ("tcp", "tls"):
        return
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            if scheme == "tls":
                return
            sock.settimeout(timeout_s)
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise SchedulerError(f"scheduler '{address}': closed the connection without a dask handshake")
                head += chunk
    except socket.timeout:
        raise SchedulerError(f"scheduler '{address}': no dask handshake within {timeout_s:g} s "
                         "(is it a dask scheduler?)") from None
    except OSError as exc:
        raise SchedulerError(f"scheduler '{address}': cannot connect ({exc.strerror or exc})") from None
    n = int.from_bytes(head, "little")
    if not 0 < n < 64 * 2**20:
        raise SchedulerError(f"scheduler '{address}': does not speak the dask protocol (first bytes {head!r})")

