"""Link addresses: ``udpin://HOST:PORT``, ``udpout://HOST:PORT``, ``tcp://HOST:PORT``, ``serial://DEV:BAUD``.

``udpin`` listens on HOST:PORT and answers whoever spoke last (MAVSDK's and PX4 SITL's offboard port 14540 is
used this way); ``udpout`` sends to a fixed peer from an ephemeral port; ``tcp`` connects to a server (e.g.
ArduPilot SITL's 5760); ``serial`` opens a UART (the flight controller's TELEM port) at BAUD.
"""

from __future__ import annotations

from dataclasses import dataclass

SCHEMES = ("udpin", "udpout", "tcp", "serial")
BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1000000, 1500000, 2000000, 3000000)


class LinkUrlError(ValueError):
    """A link URL that cannot be used; the message names the URL and what is wrong."""


@dataclass(frozen=True)
class LinkAddress:
    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial://{self.device}:{self.baud}"
        return f"{self.scheme}://{self.host}:{self.port}"


def parse_link_url(url: str) -> LinkAddress:
    if not isinstance(url, str) or "://" not in url:
        raise LinkUrlError(f"link {url!r}: expected SCHEME://..., one of {', '.join(s + '://' for s in SCHEMES)}")
    scheme, rest = url.split("://", 1)
    if scheme not in SCHEMES:
        hint = " (use udpin:// to listen or udpout:// to send)" if scheme == "udp" else ""
        raise LinkUrlError(f"link {url!r}: unknown scheme {scheme!r}{hint}; expected one of {', '.join(SCHEMES)}")
    if scheme == "serial":
        dev, sep, baud = rest.rpartition(":")
        if not sep or not dev:
            raise LinkUrlError(f"link {url!r}: expected serial://DEVICE:BAUD, e.g. serial:///dev/ttyAMA0:921600")
        if not baud.isdigit() or int(baud) not in BAUDS:
            raise LinkUrlError(f"link {url!r}: baud {baud!r} is not a standard rate ({', '.join(map(str, BAUDS))})")
        return LinkAddress("serial", device=dev, baud=int(baud))
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise LinkUrlError(f"link {url!r}: expected {scheme}://HOST:PORT with a port in 1..65535")
    host = host.strip("[]") or ("0.0.0.0" if scheme == "udpin" else "127.0.0.1")
    return LinkAddress(scheme, host=host, port=int(port))
