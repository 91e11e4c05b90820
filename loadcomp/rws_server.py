"""A Robot Web Services 1.0 server as an IRC5 (RobotWare 6) answers it, for the simulated controller.

- HTTP Digest authentication (MD5, qop=auth) against one user; after a successful login the controller
  issues the cookies ``-http-session-`` and ``ABBCX``, and a request carrying them needs no digest.
- A small session pool (``max_sessions``): a login beyond it answers 503, as the controller does.
- ``GET /rw/rapid/symbol/data/RAPID/{task}[/{module}]/{symbol}?json=1`` → ``rap-data`` with the RAPID
  literal in ``value``; unknown symbol → 400 with ``_embedded.status``.
- ``GET /rw/rapid/execution``, ``/rw/panel/ctrlstate``, ``/rw/panel/opmode``, ``/logout``.
- RWS 2.0 forms (``/rw/rapid/symbol/RAPID/{task}/{module}/{symbol}/data``, ``/rw/panel/ctrl-state``,
  ``Accept: application/hal+json;v=2.0``, Basic auth) are served when ``version=2``.
Responses are JSON when ``?json=1`` (v1) or the v2 Accept header is given, XHTML otherwise.
"""

from __future__ import annotations

import base64
import hashlib
import json
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

REALM = "validusers@robapi.abb"


def _md5(text: str) -> str:
    return hashlib.md5(text.encode()).hexdigest()  # noqa: S324 - the protocol's algorithm


def parse_digest_header(value: str) -> dict[str, str]:
    """Parse ``Digest k="v", k2=v2`` into a dict (quoted or bare values)."""
    if not value.lower().startswith("digest "):
        return {}
    out: dict[str, str] = {}
    rest = value[7:]
    i = 0
    while i < len(rest):
        while i < len(rest) and rest[i] in " ,":
            i += 1
        eq = rest.find("=", i)
        if eq < 0:
            break
        key = rest[i:eq].strip()
        i = eq + 1
        if i < len(rest) and rest[i] == '"':
            end = rest.find('"', i + 1)
            if end < 0:
                end = len(rest)
            out[key] = rest[i + 1 : end]
            i = end + 1
        else:
            end = rest.find(",", i)
            if end < 0:
                end = len(rest)
            out[key] = rest[i:end].strip()
            i = end
    return out


@dataclass
class ControllerState:
    """What the simulated controller exposes; ``variables`` maps ``task/module/symbol`` → literal."""

    variables: dict[str, str] = field(default_factory=dict)
    exec_state: str = "running"
    ctrl_state: str = "motoron"
    opmode: str = "AUTO"
    cycle: str = "forever"
    lock: threading.Lock = field(default_factory=threading.Lock)

    def set(self, task: str, module: str, symbol: str, literal: str) -> None:
        with self.lock:
            self.variables[f"{task}/{module}/{symbol}"] = literal

    def lookup(self, task: str, module: str | None, symbol: str) -> str | None:
        with self.lock:
            if module is not None:
                return self.variables.get(f"{task}/{module}/{symbol}")
            for key, value in self.variables.items():  # task-global form: search the task's modules
                t, _m, s = key.split("/")
                if t == task and s == symbol:
                    return value
            return None


@dataclass
class _Session:
    cookie: str
    abbcx: str
    last_used: float


class SessionPool:
    """Sessions keyed by cookie; at most ``max_sessions`` at once (expire after ``ttl_s`` idle)."""

    def __init__(self, max_sessions: int, ttl_s: float = 600.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.max_sessions = max_sessions
        self.ttl_s = ttl_s
        self._clock = clock
        self._by_cookie: dict[str, _Session] = {}
        self._lock = threading.Lock()
        self.logins = 0

    def _expire(self) -> None:
        now = self._clock()
        for k in [k for k, s in self._by_cookie.items() if now - s.last_used > self.ttl_s]:
            del self._by_cookie[k]

    def open(self) -> _Session | None:
        with self._lock:
            self._expire()
            if len(self._by_cookie) >= self.max_sessions:
                return None
            s = _Session(secrets.token_hex(16), secrets.token_hex(24), self._clock())
            self._by_cookie[s.cookie] = s
            self.logins += 1
            return s

    def touch(self, cookie: str | None, abbcx: str | None) -> bool:
        with self._lock:
            s = self._by_cookie.get(cookie or "")
            if s is None or s.abbcx != abbcx:
                return False
            s.last_used = self._clock()
            return True

    def close(self, cookie: str | None) -> None:
        with self._lock:
            self._by_cookie.pop(cookie or "", None)

    def clear(self) -> None:
        with self._lock:
            self._by_cookie.clear()

    def __len__(self) -> int:
        with self._lock:
            return len(self._by_cookie)


@dataclass
class RwsServerConfig:
    user: str = "Default User"
    password: str = "robotics"
    max_sessions: int = 70
    version: int = 1
    delay_s: float = 0.0  # artificial response delay (slow-controller tests)


def _cookies(header: str | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for part in (header or "").split(";"):
        if "=" in part:
            k, v = part.split("=", 1)
            out[k.strip()] = v.strip()
    return out


def _make_handler(state: ControllerState, cfg: RwsServerConfig, pool: SessionPool,
                  nonces: set[str]) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "Appweb/4"  # what an IRC5 announces
        protocol_version = "HTTP/1.1"

        def log_message(self, format: str, *args: object) -> None:  # noqa: A002
            return  # quiet: the simulator must not log credentials or flood stdout

        # -- responses ---------------------------------------------------------------------------
        def _send(self, code: int, body: bytes, ctype: str, extra: dict[str, str] | None = None) -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            for k, v in (extra or {}).items():
                self.send_header(k, v)
            self.end_headers()
            self.wfile.write(body)

        def _wants_json(self) -> bool:
            q = parse_qs(urlsplit(self.path).query)
            accept = self.headers.get("Accept", "")
            return q.get("json") == ["1"] or "hal+json" in accept

        def _send_state(self, states: list[dict[str, str]], extra: dict[str, str] | None = None) -> None:
            if self._wants_json():
                if cfg.version == 2:
                    doc: dict[str, object] = {"_links": {"base": {"href": "/rw/"}}, "state": states}
                    ctype = "application/hal+json;v=2.0"
                else:
                    doc = {"_links": {"base": {"href": "/rw/"}}, "_embedded": {"_state": states}}
                    ctype = "application/json"
                self._send(200, json.dumps(doc).encode(), ctype, extra)
            else:
                items = "".join(
                    f'<li class="{s.get("_type", "")}" title="{s.get("_title", "")}">'
                    + "".join(f'<span class="{k}">{v}</span>' for k, v in s.items() if not k.startswith("_"))
                    + "</li>"
                    for s in states
                )
                html = f'<?xml version="1.0"?><html><body><div class="state"><ul>{items}</ul></div></body></html>'
                self._send(200, html.encode(), "application/xhtml+xml", extra)

        def _send_error(self, code: int, msg: str, extra: dict[str, str] | None = None) -> None:
            body = json.dumps({"_embedded": {"status": {"code": -1073445859 if code == 400 else code, "msg": msg}}})
            self._send(code, body.encode(), "application/json", extra)

        def _challenge(self) -> None:
            if cfg.version == 2:
                header = f'Basic realm="{REALM}"'
            else:
                nonce = secrets.token_hex(16)
                nonces.add(nonce)
                header = (
                    f'Digest realm="{REALM}", domain="127.0.0.1", qop="auth", nonce="{nonce}", '
                    f'opaque="{secrets.token_hex(8)}", algorithm="MD5", stale="FALSE"'
                )
            self._send_error(401, "Unauthorized", {"WWW-Authenticate": header})

        # -- authentication ----------------------------------------------------------------------
        def _credentials_ok(self) -> bool:
            auth = self.headers.get("Authorization", "")
            if cfg.version == 2:
                if not auth.lower().startswith("basic "):
                    return False
                try:
                    user, _, pw = base64.b64decode(auth[6:]).decode().partition(":")
                except (ValueError, UnicodeDecodeError):
                    return False
                return secrets.compare_digest(user, cfg.user) and secrets.compare_digest(pw, cfg.password)
            d = parse_digest_header(auth)
            if not d or d.get("username") != cfg.user or d.get("nonce") not in nonces:
                return False
            ha1 = _md5(f"{cfg.user}:{REALM}:{cfg.password}")
            ha2 = _md5(f"{self.command}:{d.get('uri', '')}")
            if d.get("qop"):
                expected = _md5(f"{ha1}:{d['nonce']}:{d.get('nc', '')}:{d.get('cnonce', '')}:{d['qop']}:{ha2}")
            else:
                expected = _md5(f"{ha1}:{d['nonce']}:{ha2}")
            return secrets.compare_digest(expected, d.get("response", ""))

        def _authorize(self) -> tuple[bool, dict[str, str]]:
            """(allowed, Set-Cookie headers to send)."""
            jar = _cookies(self.headers.get("Cookie"))
            if pool.touch(jar.get("-http-session-"), jar.get("ABBCX")):
                return True, {}
            if not self.headers.get("Authorization"):
                self._challenge()
                return False, {}
            if not self._credentials_ok():
                self._challenge()
                return False, {}
            session = pool.open()
            if session is None:
                self._send_error(503, "Too many sessions: the session pool is full")
                return False, {}
            cookies = {
                "Set-Cookie": f"-http-session-={session.cookie}; path=/; domain=127.0.0.1; httponly",
            }
            self._abbcx = f"ABBCX={session.abbcx}; path=/; domain=127.0.0.1; httponly"
            return True, cookies

        def end_headers(self) -> None:  # second Set-Cookie header (send_header takes one per call)
            abbcx = getattr(self, "_abbcx", None)
            if abbcx:
                self.send_header("Set-Cookie", abbcx)
                self._abbcx = None
            super().end_headers()

        # -- routes ------------------------------------------------------------------------------
        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            if cfg.delay_s:
                time.sleep(cfg.delay_s)
            ok, set_cookie = self._authorize()
            if not ok:
                return
            path = urlsplit(self.path).path.rstrip("/")
            parts = [p for p in path.split("/") if p]
            if path == "/logout":
                pool.close(_cookies(self.headers.get("Cookie")).get("-http-session-"))
                self._send(204, b"", "application/json", set_cookie)
                return
            if path == "/rw/rapid/execution":
                with state.lock:
                    st = {"_type": "rap-execution", "_title": "execution",
                          "ctrlexecstate": state.exec_state, "cycle": state.cycle}
                self._send_state([st], set_cookie)
                return
            if path in ("/rw/panel/ctrlstate", "/rw/panel/ctrl-state"):
                with state.lock:
                    st = {"_type": "pnl-ctrlstate", "_title": "ctrlstate", "ctrlstate": state.ctrl_state}
                self._send_state([st], set_cookie)
                return
            if path == "/rw/panel/opmode":
                with state.lock:
                    st = {"_type": "pnl-opmode", "_title": "opmode", "opmode": state.opmode}
                self._send_state([st], set_cookie)
                return
            symbol = self._symbol_path(parts)
            if symbol is not None:
                task, module, name = symbol
                value = state.lookup(task, module, name)
                title = "/".join(p for p in ("RAPID", task, module, name) if p)
                if value is None:
                    self._send_error(400, f"symbol {title} not found", set_cookie)
                    return
                self._send_state([{"_type": "rap-data", "_title": title, "value": value}], set_cookie)
                return
            self._send_error(404, f"no resource {path}", set_cookie)

        def _symbol_path(self, parts: list[str]) -> tuple[str, str | None, str] | None:
            # v1: rw/rapid/symbol/data/RAPID/task[/module]/symbol
            if parts[:5] == ["rw", "rapid", "symbol", "data", "RAPID"] and len(parts) in (7, 8):
                rest = parts[5:]
                return (rest[0], rest[1], rest[2]) if len(rest) == 3 else (rest[0], None, rest[1])
            # v2: rw/rapid/symbol/RAPID/task/module/symbol/data
            if parts[:4] == ["rw", "rapid", "symbol", "RAPID"] and len(parts) == 8 and parts[-1] == "data":
                return parts[4], parts[5], parts[6]
            return None

    return Handler


class RwsServer:
    """The HTTP server; ``start()`` runs it in a daemon thread, ``stop()`` shuts it down."""

    def __init__(self, host: str, port: int, state: ControllerState, cfg: RwsServerConfig) -> None:
        self.state = state
        self.cfg = cfg
        self.pool = SessionPool(cfg.max_sessions)
        self._nonces: set[str] = set()
        self.httpd = ThreadingHTTPServer((host, port), _make_handler(state, cfg, self.pool, self._nonces))
        self.httpd.daemon_threads = True
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="rws", daemon=True)

    @property
    def port(self) -> int:
        return int(self.httpd.server_address[1])

    def start(self) -> RwsServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
