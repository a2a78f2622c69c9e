"""The check that an address is a dask scheduler before distributed waits on it (:func:`probe_scheduler`),
for ``tpc sweep --scheduler`` and the settings that name one (:func:`probe_schedulers`, which
``tpc.schemes.pipeline.solve`` runs before any stage); :class:`tpc.run.pool.TaskRunner` probes its
address too. Imports no other tpc module but the errors."""

from __future__ import annotations

import socket
from typing import Any

from tpc.core.errors import SettingsError, TPCError

#: seconds to wait for a scheduler's TCP connection and its first dask frame.
CONNECT_TIMEOUT_S = 10.0
#: The settings that name a dask scheduler, probed by :func:`probe_schedulers` before a solve.
SCHEDULER_SETTINGS = ("parallel_scheduler", "segment_scheduler")


class SchedulerError(TPCError, ValueError):
    """An address is malformed, unreachable, silent or not a dask scheduler (one line)."""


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


def probe_schedulers(settings: Any) -> None:
    """Probe every scheduler a ``tpc.model.settings.Settings`` names (:data:`SCHEDULER_SETTINGS`) with
    :func:`probe_scheduler`, so that an address that is not a reachable dask scheduler is a
    :class:`SettingsError` (exit 2) when the solve starts, not when its flight stage does
    (``tpc.schemes.pipeline.solve`` calls this first). Every non-empty address is probed, whether or not
    the run reaches a stage that uses it."""
    for name in SCHEDULER_SETTINGS:
        address = getattr(settings, name, "")
        if address:
            try:
                probe_scheduler(address, what=f"setting '{name}'")
            except SchedulerError as exc:
                text = str(exc)
                if not text.startswith(f"setting '{name}'"):
                    text = f"setting '{name}' = {address!r}: {text}"
                raise SettingsError(text) from None


__all__ = ["CONNECT_TIMEOUT_S", "SCHEDULER_SETTINGS", "SchedulerError", "probe_scheduler", "probe_schedulers"]
