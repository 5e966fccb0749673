"""Who may use `lab gui`: only the browser that opened the URL it printed (`lab.gui.guard`), and
the page's files only inside `--files`.

A real server, real raw WebSocket and HTTP clients (the `websockets` package, `http.client`),
and Debian's chromium on a page from another origin. Every refused client offers what would
press the page's Start button (the very message viser's own client sends); the raw client with
the page's Origin, Host and token proves that message does press it, so a refusal here is what
keeps the session unchanged. If a viser or websockets upgrade unhooks the guard, these fail.
"""

import http.client
import http.server
import json
import os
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

import bandits
import skills
from lab.gui.guard import Guard, cookie_name, split_host
from lab.gui.server import LiveGui
from lab.gui.session import Session

__all__ = ["browser"]  # the browser fixture, shared with test_gui

SUBPROTOCOL = Subprotocol(f"viser-v{viser.__version__}")


@pytest.fixture
def live(tmp_path):
    """A fresh `lab gui` in this process, its files directory `tmp_path / "files"`."""
    with skills.use_threads(1):
        session = Session("oracle", truth_layouts=20, max_steps=200, files=tmp_path / "files")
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


# -- the page's files: only inside --files ---------------------------------------------------


def contextual_state(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(bandits.make("linucb", seed=3).state_dict()))


def test_states_load_only_from_inside_the_files_directory(live, tmp_path):
    session, files = live.session, tmp_path / "files"
    contextual_state(files / "mine.json")
    contextual_state(tmp_path / "secret.json")
    (files / "link.json").symlink_to(tmp_path / "secret.json")
    (files / "up").symlink_to(tmp_path)
    where = f"{files}/ (lab gui --files)"
    only = f"the page reads and writes files only inside {where}"
    for path, why in [
        (str(tmp_path / "secret.json"), f"is an absolute path: {only}"),
        ("../secret.json", f"'../secret.json' leads outside {where}"),
        ("link.json", f"'link.json' leads outside {where}"),
        ("up/secret.json", f"'up/secret.json' leads outside {where}"),
        ("", f"name a file inside {where}"),
        ("missing.json", f"no file 'missing.json' in {files}/"),
    ]:
        session.apply({"load_state": path})
        said = session.messages["context"]
        assert said.startswith("Refused: ") and why in said, (path, said)
        assert session.loaded is None
    session.apply({"load_state": "mine.json"})
    assert session.messages["context"] == "" and session.loaded.name == "linucb"


def test_a_state_saves_only_inside_and_replaces_a_file_only_when_asked(live, tmp_path):
    session, files = live.session, tmp_path / "files"
    session.apply({"start_run": {"bandit": "ucb", "params": "", "seed": 0, "iterations": 2}})
    end = time.monotonic() + 60
    while session.run.going and time.monotonic() < end:
        time.sleep(0.05)
    outside = tmp_path / "outside.json"
    outside.write_text("precious")
    for path in (str(outside), "../outside.json"):
        session.apply({"save_state": {"path": path, "overwrite": True}})
        assert session.messages["context"].startswith("Refused: "), session.messages
    assert outside.read_text() == "precious"
    session.apply({"save_state": {"path": "a/b.json", "overwrite": False}})
    assert session.messages["context"] == f"saved ucb's state (t = 2) to {files}/a/b.json"
    (files / "a" / "b.json").write_text("older")
    session.apply({"save_state": {"path": "a/b.json", "overwrite": False}})
    assert session.messages["context"] == (
        f"Refused: {files}/a/b.json exists: tick overwrite to replace it, or name another file"
    )
    assert (files / "a" / "b.json").read_text() == "older"
    session.apply({"save_state": {"path": "a/b.json", "overwrite": True}})
    assert json.loads((files / "a" / "b.json").read_text())["t"] == 2
    assert sorted(os.listdir(files / "a")) == ["b.json"]  # no partial file left behind
