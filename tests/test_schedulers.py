"""tpc.run.schedulers: an address is checked to be a dask scheduler before distributed waits on it
(loopback listeners only; a real scheduler: tests/test_driver.py's external cluster)."""

from __future__ import annotations

import socket
import threading

import pytest

from tpc.core.errors import SettingsError
from tpc.run.schedulers import SchedulerError, probe_scheduler, probe_schedulers


def _listener(reply: bytes | None):
    """A loopback listener that sends ``reply`` to each connection (None: stays silent); its address."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()

    def serve():
        conn, _ = srv.accept()
        try:
            if reply is not None:
                conn.sendall(reply)
            conn.recv(1)  # until the probe closes
        except OSError:  # the probe reset the connection
            pass
        finally:
            conn.close()
            srv.close()

    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{srv.getsockname()[1]}"


@pytest.mark.parametrize("reply, says", [(b"HTTP/1.0 200 OK\r\n\r\n", "does not speak the dask protocol"),
                                         (None, "no dask handshake within 0.5 s"),
                                         (b"", "closed the connection")])
def test_a_listener_that_is_not_dask_is_one_line(reply, says):
    address = _listener(reply) if reply != b"" else None
    if address is None:  # accepts and closes at once
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen()
        threading.Thread(target=lambda: srv.accept()[0].close(), daemon=True).start()
        address = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    with pytest.raises(SchedulerError) as err:
        probe_scheduler(address, 0.5)
    assert says in str(err.value) and len(str(err.value).splitlines()) == 1


def test_a_dask_frame_header_passes_and_a_malformed_address_is_named():
    probe_scheduler(_listener((123).to_bytes(8, "little")), 2.0)  # a plausible first frame: accepted
    with pytest.raises(SchedulerError, match="option '--scheduler' = 'tcp://no-port': not a scheduler address"):
        probe_scheduler("tcp://no-port")


def test_probe_schedulers_names_the_setting():
    class S:
        parallel_scheduler = _listener(b"HTTP/1.0 200 OK\r\n\r\n")
        segment_scheduler = ""

    with pytest.raises(SettingsError, match="setting 'parallel_scheduler'") as err:
        probe_schedulers(S())
    assert len(str(err.value).splitlines()) == 1
