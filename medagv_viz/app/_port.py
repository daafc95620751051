"""Checking the port before viser binds it: viser silently moves to the next free port, and a
user who asked for 8080 must hear why they did not get it."""

from __future__ import annotations

import errno
import socket


class PortError(OSError):
    """The server cannot listen where asked; the message says why and what to pass."""


class PortBusyError(PortError):
    """Another program listens on the requested port."""


def check_port(host: str, port: int, option: str = "--port") -> None:
    """Bind a probe socket the way viser will (address reuse on), then let it go.

    With SO_REUSEADDR the TIME_WAIT sockets a just-stopped server leaves behind do not block
    a restart, while a live listener still does (Linux refuses a second listener)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, ValueError) as exc:
        raise PortError(
            f"--host {host!r}: not an address or a known host name ({exc}); "
            "e.g. --host 127.0.0.1 or --host 0.0.0.0"
        ) from None
    if port == 0:
        return
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except PermissionError:
            raise PortError(
                f"{option} {port}: permission denied (ports below 1024 need privileges); "
                "pass --port 8080 or another port >= 1024"
            ) from None
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PortBusyError(
                    f"{option} {port}: port {port} on {host} is busy (another medagv-viz?); "
                    f"pass {option} N, or {option} 0 for any free port"
                ) from None
            if exc.errno == errno.EADDRNOTAVAIL:
                raise PortError(
                    f"--host {host}: not an address of this machine; "
                    "e.g. --host 127.0.0.1 or --host 0.0.0.0"
                ) from None
            raise PortError(
                f"--host {host} {option} {port}: cannot listen ({exc.strerror})"
            ) from None
