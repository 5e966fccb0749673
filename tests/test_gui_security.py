"""Who may use `lab gui`: only the browser that opened the URL it printed (`lab.gui.guard`); and
the page writes no file on the server (states and plots go through the browser).

A real server, real raw WebSocket and HTTP clients (the `websockets` package, `http.client`),
and Debian's chromium on a page from another origin. Every refused client offers what would
press the page's Start button (the very message viser's own client sends); the raw client with
the page's Origin, Host and token proves that message does press it, so a refusal here is what
keeps the session unchanged. If a viser or websockets upgrade unhooks the guard, these fail.
"""

import http.client
import http.server
import json
import socket
import threading
import time
from pathlib import Path

import msgspec.msgpack
import pytest
import viser
import viser._messages
from playwright.sync_api import expect
from servers import free_ports
from test_gui import SCREENSHOTS, TIMEOUT_MS, browser, open_page
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect
from websockets.typing import Subprotocol

import skills
from lab.gui.downloads import MAKERS
from lab.gui.guard import Guard, cookie_name, split_host
from lab.gui.server import LiveGui
from lab.gui.session import Session

__all__ = ["browser"]  # the browser fixture, shared with test_gui

SUBPROTOCOL = Subprotocol(f"viser-v{viser.__version__}")


@pytest.fixture
def live(tmp_path):
    """A fresh `lab gui` in this process."""
    with skills.use_threads(1):
        session = Session("oracle", truth_layouts=20, max_steps=200)
        session.wait_for_skills()
        served = LiveGui(session, "127.0.0.1", free_ports(1)[0])
        yield served
        served.close()


def port_of(live: LiveGui) -> int:
    return live.page.server.get_port()


def press_start(live: LiveGui) -> list[bytes]:
    """What a viser client sends to press Start: its camera (viser counts a client connected
    from its first camera message on), then the button's update."""
    camera = viser._messages.ViewerCameraMessage(
        (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 5.0), 1.0, 0.01, 100.0, 600, 800, (0, 0, 0), (0, 0, 1)
    )
    button = viser._messages.GuiUpdateMessage(live.page.start_button._impl.uuid, {"value": True})
    return [msgspec.msgpack.encode(m.as_serializable_dict()) for m in (camera, button)]


def the_cookie(live: LiveGui, token: str = "") -> str:
    return f"{cookie_name(port_of(live))}={token or live.page.guard.token}"


def websocket(live: LiveGui, origin: str | None, cookie: str | None, host: str = "127.0.0.1"):
    """A raw WebSocket client of the page's server, as `host` names it (its Host header)."""
    port = port_of(live)
    return connect(
        f"ws://{host}:{port}/",
        sock=socket.create_connection(("127.0.0.1", port)),
        origin=origin,
        additional_headers={"Cookie": cookie} if cookie else None,
        subprotocols=[SUBPROTOCOL],
        open_timeout=10,
    )


def untouched(live: LiveGui) -> None:
    """The session as it started: no bandit run, however long a late message takes."""
    time.sleep(1.0)
    assert live.session.runs_started == 0 and live.session.run is None


def test_the_pages_own_origin_host_and_token_connect_and_drive_it(live):
    """The positive control: this client, and its message, are what the others try to be."""
    origin = f"http://127.0.0.1:{port_of(live)}"
    with websocket(live, origin, the_cookie(live)) as client:
        for message in press_start(live):
            client.send(message)
        end = time.monotonic() + 30
        while live.session.runs_started == 0 and time.monotonic() < end:
            time.sleep(0.05)
    assert live.session.runs_started == 1, "the page's own client could not press Start"
    assert live.page.guard.checked >= 1  # the guard is hooked into viser's server


REFUSED = {
    # name: (Origin, the token cookie?, the name the client calls the server, refusal text)
    "another origin": (
        "http://evil.example",
        True,
        "127.0.0.1",
        "from Origin 'http://evil.example'",
    ),
    "another port of this host": ("http://127.0.0.1:1", True, "127.0.0.1", "from Origin"),
    "no origin": (None, True, "127.0.0.1", "from Origin ''"),
    "no token": ("http://127.0.0.1:{port}", False, "127.0.0.1", "no token: open the URL"),
    "a wrong token": ("http://127.0.0.1:{port}", "wrong", "127.0.0.1", "a wrong token"),
    "a rebinding host": ("http://evil.example:{port}", True, "evil.example", "Host 'evil.ex"),
}


@pytest.mark.parametrize("case", REFUSED)
def test_a_websocket_from_anyone_else_is_refused(live, case):
    origin, token, host, why = REFUSED[case]
    port = port_of(live)
    origin = origin and origin.format(port=port)
    cookie = the_cookie(live, "not-the-token" if token == "wrong" else "") if token else None
    with pytest.raises(InvalidStatus) as refused:
        with websocket(live, origin, cookie, host) as client:
            for message in press_start(live):
                client.send(message)
    assert refused.value.response.status_code == 403
    assert why.replace("{port}", str(port)) in refused.value.response.body.decode()
    untouched(live)


def get(live: LiveGui, path: str, host: str = "", cookie: str = "") -> http.client.HTTPResponse:
    port = port_of(live)
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    headers = {"Host": host or f"127.0.0.1:{port}", **({"Cookie": cookie} if cookie else {})}
    connection.request("GET", path, headers=headers)
    response = connection.getresponse()
    response.body = response.read()
    return response


def test_the_page_needs_its_token_once_then_its_cookie(live):
    token = live.page.guard.token
    assert live.url == f"http://127.0.0.1:{port_of(live)}/?token={token}"
    bare = get(live, "/")
    assert bare.status == 403 and b"open the URL that lab gui printed" in bare.body
    assert get(live, "/?token=guessed").status == 403
    first = get(live, f"/?token={token}")
    assert first.status == 200 and b"<html" in first.body
    assert first.getheader("Set-Cookie") == (
        f"{the_cookie(live)}; HttpOnly; SameSite=Strict; Path=/"
    )
    again = get(live, "/", cookie=the_cookie(live))  # a reload, a page's own scripts
    assert again.status == 200 and again.getheader("Set-Cookie") is None
    assert get(live, "/", cookie=the_cookie(live, "guessed")).status == 403
    for host in ("evil.example", f"evil.example:{port_of(live)}", "127.0.0.1:1"):
        assert get(live, f"/?token={token}", host=host).status == 403  # DNS rebinding


def test_host_headers_name_their_port():
    assert split_host("127.0.0.1:8080") == ("127.0.0.1", 8080)
    assert split_host("LocalHost") == ("localhost", 80)
    assert split_host("[::1]:9") == ("[::1]", 9)
    assert split_host("127.0.0.1:80:1") == ("127.0.0.1", None)
    assert split_host("[::1]x") == ("[::1]", None)
    assert Guard("127.0.0.1").names == {"127.0.0.1", "localhost", "[::1]"}
    assert Guard("0.0.0.0").names is None  # any name reaches it: the token decides


EVIL_PAGE = """<!doctype html><title>elsewhere</title><script>
const press = %s.map((bytes) => new Uint8Array(bytes));
window.results = {};
for (const target of %s) {
  const ws = new WebSocket(target, ["%s"]);
  ws.onopen = () => { press.forEach((m) => ws.send(m)); said(target, "opened"); };
  ws.onclose = (event) => { if (!window.results[target]) said(target, "refused " + event.code); };
}
function said(target, what) {
  window.results[target] = what;
  document.body.innerText = "another origin's page:\\n" + JSON.stringify(window.results, null, 1);
}
</script>"""


@pytest.fixture
def elsewhere(live):
    """A second web server, on another port of this host, serving a page that tries to press
    the GUI's Start button over WebSockets."""
    port = port_of(live)
    targets = [f"ws://127.0.0.1:{port}/", f"ws://localhost:{port}/"]
    press = [list(message) for message in press_start(live)]
    html = EVIL_PAGE % (json.dumps(press), json.dumps(targets), SUBPROTOCOL)

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            body = html.encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}/", targets
    server.shutdown()
    server.server_close()


def test_a_page_from_another_origin_in_the_same_browser_is_refused(browser, live, elsewhere):
    page = open_page(browser, live.url)  # the real page first: the browser holds its cookie
    cookies = page.context.cookies()
    assert [c["name"] for c in cookies] == [cookie_name(port_of(live))], cookies
    assert cookies[0]["httpOnly"] and cookies[0]["sameSite"] == "Strict"
    other = page.context.new_page()  # same browser, same cookie jar
    url, targets = elsewhere
    try:
        other.goto(url)
        other.wait_for_function(
            f"() => Object.keys(window.results).length === {len(targets)}", timeout=TIMEOUT_MS
        )
        results = other.evaluate("() => window.results")
        assert all(said.startswith("refused") for said in results.values()), results
        untouched(live)
        page.reload()  # the real page still works, from its cookie
        expect(page.get_by_text("no episode finished yet")).to_be_visible(timeout=TIMEOUT_MS)
    finally:
        SCREENSHOTS.mkdir(exist_ok=True)
        page.screenshot(path=SCREENSHOTS / "test_a_page_from_another_origin_real_page.png")
        other.screenshot(path=SCREENSHOTS / "test_a_page_from_another_origin_other_page.png")
        page.context.close()


def test_the_bare_address_without_its_token_shows_why(browser, live):
    context = browser.new_context()
    try:
        page = context.new_page()
        response = page.goto(f"http://127.0.0.1:{port_of(live)}/")
        assert response.status == 403
        expect(page.get_by_text("open the URL that lab gui printed")).to_be_visible()
    finally:
        context.close()


# -- the page's files: none on the server -----------------------------------------------------


def test_the_page_writes_no_file_on_the_server_its_states_go_through_the_browser(
    live, tmp_path, monkeypatch
):
    """A bandit state and the plots are downloads; a state comes back as an upload: what the
    page does leaves the server's disk as it was (a recording only with --record)."""
    monkeypatch.chdir(tmp_path)
    session, before = live.session, sorted(Path(tmp_path).rglob("*"))
    session.apply({"start_run": {"bandit": "linucb", "params": "", "seed": 0, "iterations": 2}})
    end = time.monotonic() + 60
    while session.run.going and time.monotonic() < end:
        time.sleep(0.05)
    made = {kind: make(session) for kind, make in MAKERS.items()}  # as the page sends them
    name, content = made["state"]
    assert name == f"{session.run.spec.name}-t2.json"
    session.apply({"load_state": (name, content)})
    assert session.loaded.state_dict() == session.run.bandit.state_dict()
    session.apply({"load_state": ("big.json", b" " * (50 * 2**20 + 1))})
    assert (
        "big.json is 52,428,801 bytes: a bandit state is at most 50 MB"
        in (session.messages["context"])
    )
    assert sorted(Path(tmp_path).rglob("*")) == before
