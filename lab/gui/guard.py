"""`Guard`: only the browser that opened the URL `lab gui` printed may use its page.

viser 1.1 accepts every WebSocket connection, whatever its Origin or Host: without a guard, a
page from any other site open in the same browser could drive the GUI (press Start, save a
bandit state). The guard checks every request, page and WebSocket alike, before viser sees it:

- Host: served on a loopback address, only this server's own loopback names and port
  (127.0.0.1, localhost, [::1], the address served on): a DNS-rebinding page, which reaches
  the port under a name of its own, is refused;
- the secret token of the printed URL (`/?token=T`), in the query or in the cookie the page
  got with it (`lab-gui-token-PORT`, HttpOnly, SameSite=Strict, Path=/): viser's client opens
  its WebSocket at the page's address without the query, so the cookie carries the token there,
  and a reload works from the cookie alone;
- a WebSocket's Origin equal to `http://<its Host>`: a page from anywhere else, another port
  of this host included (a cookie does not tell ports apart, so it would carry the token), is
  refused.

A refused request gets 403 and one line saying why, and reaches nothing of viser.

How it hooks in: viser builds its server with `websockets.asyncio.server.serve(handler, ...,
process_request=viser_http_server)` (in `viser.infra._infra.WebsockServer`, on a thread that
`ViserServer.__init__` waits for), looking the function up when it calls it, and offers no hook
of its own. `guarded_viser_server` replaces that one module attribute while one `ViserServer`
is built, with a `serve` that puts `Guard.check` before viser's own `process_request` (the
public websockets way to answer a handshake with an HTTP response), then puts the original
back. Had viser not called it, the server is stopped and a RuntimeError says so: a viser or
websockets upgrade that changes how the server is built fails loudly (tests/test_gui_security.py
also tries real refused connections), never silently unguarded.
"""

from __future__ import annotations

import contextlib
import hmac
import http
import io
import ipaddress
import secrets
import threading
from collections.abc import Awaitable, Callable
from typing import Any
from urllib.parse import parse_qs, urlsplit

import viser
import websockets.asyncio.server
from websockets.asyncio.server import ServerConnection
from websockets.http11 import Request, Response

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
ProcessRequest = Callable[[ServerConnection, Request], Awaitable[Response | None] | Response | None]
_BUILDING = threading.Lock()
"""Held while `websockets.asyncio.server.serve` is replaced: one guarded build at a time."""


def is_loopback(host: str) -> bool:
    """Whether `host` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def url_host(host: str) -> str:
    """`host` as a URL writes it: an IPv6 address in brackets."""
    return f"[{host}]" if ":" in host else host


def split_host(host: str) -> tuple[str, int | None]:
    """A Host header's name (lower case) and port (80 where it names none, None if malformed)."""
    if host.startswith("["):
        end = host.find("]") + 1
        name, rest = host[:end], host[end:]
    else:
        name, colon, port = host.partition(":")
        rest = colon + port
    if not rest:
        return name.lower(), 80
    digits = rest[1:]
    if not rest.startswith(":") or not (digits.isascii() and digits.isdigit()):
        return name.lower(), None
    return name.lower(), int(digits)


def one_header(request: Request, name: str) -> str:
    """The request's header `name`, or "" if it has none or several."""
    values = request.headers.get_all(name)
    return values[0] if len(values) == 1 else ""


def cookie_name(port: int) -> str:
    """The token's cookie for the server on `port` (cookies are shared by all ports of a host)."""
    return f"lab-gui-token-{port}"


class Guard:
    """Checks each request to a `lab gui` server: its Host, its token, a WebSocket's Origin."""

    def __init__(self, host: str, token: str = "") -> None:
        self.token = token or secrets.token_urlsafe(32)
        """the secret of the printed URL"""
        self.names = {*LOOPBACK_NAMES, url_host(host).lower()} if is_loopback(host) else None
        """the Host names accepted (None: any, when not served on loopback)"""
        self.checked = 0
        """requests checked so far (a test proves the hook is in place)"""

    def url(self, host: str, port: int) -> str:
        """The page's URL with its token: the one to print."""
        return f"http://{url_host(host)}:{port}/?token={self.token}"

    def check(self, connection: ServerConnection, request: Request) -> str:
        """Why `request` is refused ("" if it is not)."""
        self.checked += 1
        port = connection.local_address[1]
        host = one_header(request, "Host")
        if self.names is not None and split_host(host) not in {(n, port) for n in self.names}:
            return f"Host {host!r} is not this server's (http://127.0.0.1:{port})"
        if request.headers.get_all("Upgrade"):  # a WebSocket's handshake
            origin = one_header(request, "Origin")
            if origin.lower() != f"http://{host}".lower():
                return f"a WebSocket from Origin {origin!r}: only this page's own may connect"
            token = self._cookie(request, port)
        else:
            token = self._query_token(request) or self._cookie(request, port)
        if not token:
            return "no token: open the URL that lab gui printed (http://HOST:PORT/?token=...)"
        if not hmac.compare_digest(token.encode(), self.token.encode()):
            return "a wrong token: open the URL that lab gui printed"
        return ""

    def before(self, inner: ProcessRequest | None) -> ProcessRequest:
        """A `process_request` that refuses what `check` refuses, else asks `inner` (viser's),
        setting the token's cookie on a page requested with the token in its URL."""

        async def process_request(connection: ServerConnection, request: Request) -> Any:
            refused = self.check(connection, request)
            if refused:
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"lab gui: {refused}\n")
            response = inner(connection, request) if inner is not None else None
            if isinstance(response, Awaitable):
                response = await response
            if response is not None and self._query_token(request):
                port = connection.local_address[1]
                response.headers["Set-Cookie"] = (
                    f"{cookie_name(port)}={self.token}; HttpOnly; SameSite=Strict; Path=/"
                )
            return response

        return process_request

    @staticmethod
    def _query_token(request: Request) -> str:
        return parse_qs(urlsplit(request.path).query).get("token", [""])[0]

    @staticmethod
    def _cookie(request: Request, port: int) -> str:
        wanted = cookie_name(port)
        for header in request.headers.get_all("Cookie"):
            for pair in header.split(";"):
                name, _, value = pair.strip().partition("=")
                if name == wanted:
                    return value
        return ""


def guarded_viser_server(guard: Guard, **kwargs: Any) -> viser.ViserServer:
    """`viser.ViserServer(**kwargs)`, every request to it checked by `guard` first (see the
    module docstring); RuntimeError if viser did not build its server the way the hook expects."""
    original = websockets.asyncio.server.serve
    hooked: list[bool] = []

    def serve(*args: Any, **options: Any) -> Any:
        options["process_request"] = guard.before(options.get("process_request"))
        hooked.append(True)
        return original(*args, **options)

    with _BUILDING:
        websockets.asyncio.server.serve = serve  # type: ignore[misc,assignment]
        try:  # viser prints a banner with the page's address but not its token: not shown
            with contextlib.redirect_stdout(io.StringIO()):
                server = viser.ViserServer(**kwargs)
        finally:
            websockets.asyncio.server.serve = original  # type: ignore[misc]
    if not hooked:
        server.stop()
        raise RuntimeError(
            f"lab gui cannot guard viser {viser.__version__}'s server: it was not built with "
            "websockets.asyncio.server.serve (see lab/gui/guard.py)"
        )
    return server
