"""A Robot Web Services server as an IRC5 (RWS 1.0) or OmniCore (RWS 2.0) answers it, for the sim.

RWS 1.0 (``version=1``): HTTP, Digest authentication (MD5, qop=auth) against one user; after a
successful login the controller issues the cookies ``-http-session-`` and ``ABBCX``, and a request
carrying them needs no credentials. RWS 2.0 (``version=2``): the same over HTTPS (``tls`` = cert and
key files) with Basic authentication.

- A small session pool (``max_sessions``): a login beyond it answers 503 with
  ``_embedded.status.msg`` naming the session limit, as the controller does; ``GET /logout`` frees
  the caller's session; idle sessions expire after ``session_ttl_s``.
- ``GET /rw/rapid/symbol/data/RAPID/{task}[/{module}]/{symbol}?json=1`` (1.0) or
  ``/rw/rapid/symbol/RAPID/{task}/{module}/{symbol}/data`` (2.0) → ``rap-data`` with the RAPID
  literal in ``value``; unknown symbol → 400 with ``_embedded.status``.
- ``GET /rw/rapid/execution``, ``/rw/panel/ctrlstate`` (1.0) or ``/rw/panel/ctrl-state`` (2.0),
  ``/rw/panel/opmode``, ``/logout``.
- JSON when ``?json=1`` (1.0) or ``Accept: application/hal+json;v=2.0`` (2.0), XHTML otherwise.
- Faults for tests: ``delay_s`` (slow controller, read at every request, may be changed while
  running), :meth:`RwsServer.restart` (controller restart: every session and nonce forgotten,
  open connections cut).

Counters (``RwsServer.stats``): requests, logins, auth_failures, session_limit, active sessions.
Nothing is logged: the simulator must not print credentials.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import secrets
import socket
import ssl
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

REALM = "validusers@robapi.abb"
MAX_NONCES = 1024
SESSION_LIMIT_MSG = "Too many sessions: the controller's session pool is full"
POLL_S = 0.05
"""How often a simulator's HTTP server thread checks for its stop (RWS here, netftapi2.xml in
``services/netft_sim.py``), s: ``serve_forever``'s 0.5 s default would hold every stop that long."""


def _md5(text: str) -> str:
    return hashlib.md5(text.encode()).hexdigest()  # noqa: S324 - the protocol's algorithm


def parse_digest_header(value: str) -> dict[str, str]:
    """Parse ``Digest k="v", k2=v2`` into a dict (quoted or bare values); {} if not Digest.

    Never raises: a malformed header gives whatever pairs could be read (a missing closing quote
    takes the rest of the header).
    """
    if not isinstance(value, str) or not value[:7].lower() == "digest ":
        return {}
    out: dict[str, str] = {}
    rest = value[7:]
    i = 0
    while i < len(rest):
        while i < len(rest) and rest[i] in " ,\t":
            i += 1
        eq = rest.find("=", i)
        if eq < 0:
            break
        key = rest[i:eq].strip().lower()
        i = eq + 1
        while i < len(rest) and rest[i] in " \t":
            i += 1
        if i < len(rest) and rest[i] == '"':
            end = rest.find('"', i + 1)
            if end < 0:
                end = len(rest)
            val = rest[i + 1 : end]
            i = end + 1
        else:
            end = rest.find(",", i)
            if end < 0:
                end = len(rest)
            val = rest[i:end].strip()
            i = end
        if key:
            out[key] = val
    return out


def digest_response(
    user: str, password: str, method: str, uri: str, fields: dict[str, str]
) -> str:
    """The RFC 2617 ``response`` value (MD5) for ``fields`` (nonce, and nc, cnonce, qop if qop)."""
    ha1 = _md5(f"{user}:{REALM}:{password}")
    ha2 = _md5(f"{method}:{uri}")
    if fields.get("qop"):
        return _md5(
            f"{ha1}:{fields.get('nonce', '')}:{fields.get('nc', '')}:{fields.get('cnonce', '')}:"
            f"{fields['qop']}:{ha2}"
        )
    return _md5(f"{ha1}:{fields.get('nonce', '')}:{ha2}")


@dataclass
class ControllerState:
    """What the simulated controller exposes; ``variables``: ``task/module/symbol`` → literal."""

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
        """A symbol's literal; ``module`` None searches the task's modules (task-global form)."""
        with self.lock:
            if module is not None:
                return self.variables.get(f"{task}/{module}/{symbol}")
            for key, value in self.variables.items():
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

    def __init__(
        self, max_sessions: int, ttl_s: float = 600.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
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
            if self._clock() - s.last_used > self.ttl_s:
                del self._by_cookie[s.cookie]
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
    """``user``/``password``: the one account. ``delay_s``: response delay, s (slow controller).
    ``tls``: (certificate file, key file) for HTTPS (RWS 2.0 is served over HTTPS)."""

    user: str = "Default User"
    password: str = "robotics"
    max_sessions: int = 70
    session_ttl_s: float = 600.0
    version: int = 1
    delay_s: float = 0.0
    tls: tuple[Path, Path] | None = None


@dataclass
class ServerStats:
    requests: int = 0
    logins: int = 0
    auth_failures: int = 0
    session_limit: int = 0
    sessions: int = 0
    errors: int = 0


def _cookies(header: str | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for part in (header or "").split(";"):
        if "=" in part:
            k, v = part.split("=", 1)
            out[k.strip()] = v.strip()
    return out


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, addr: tuple[str, int], handler: type[BaseHTTPRequestHandler]) -> None:
        super().__init__(addr, handler)
        self.connections: set[socket.socket] = set()
        self.conn_lock = threading.Lock()
        self.errors = 0

    def handle_error(self, request: Any, client_address: Any) -> None:
        self.errors += 1  # e.g. the client gave up on a slow answer: quiet, counted

    def cut_connections(self) -> None:
        with self.conn_lock:
            conns, self.connections = list(self.connections), set()
        for c in conns:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass


class RwsServer:
    """The HTTP(S) server; ``start()`` runs it in a daemon thread, ``stop()`` shuts it down."""

    def __init__(self, host: str, port: int, state: ControllerState, cfg: RwsServerConfig) -> None:
        self.state = state
        self.cfg = cfg
        self.pool = SessionPool(cfg.max_sessions, cfg.session_ttl_s)
        self._nonces: OrderedDict[str, None] = OrderedDict()
        self._lock = threading.Lock()
        self._stats = ServerStats()
        self.httpd = _Server((host, port), _make_handler(self))
        if cfg.tls is not None:
            ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            ctx.load_cert_chain(str(cfg.tls[0]), str(cfg.tls[1]))
            self.httpd.socket = ctx.wrap_socket(self.httpd.socket, server_side=True)
        self._thread = threading.Thread(target=self.httpd.serve_forever, args=(POLL_S,),
                                        name="rws", daemon=True)

    @property
    def port(self) -> int:
        return int(self.httpd.server_address[1])

    @property
    def stats(self) -> ServerStats:
        with self._lock:
            s = ServerStats(**vars(self._stats))
        s.sessions = len(self.pool)
        s.logins = self.pool.logins
        s.errors = self.httpd.errors
        return s

    def count(self, name: str) -> None:
        with self._lock:
            setattr(self._stats, name, getattr(self._stats, name) + 1)

    def new_nonce(self) -> str:
        nonce = secrets.token_hex(16)
        with self._lock:
            self._nonces[nonce] = None
            while len(self._nonces) > MAX_NONCES:
                self._nonces.popitem(last=False)
        return nonce

    def known_nonce(self, nonce: str | None) -> bool:
        with self._lock:
            return nonce is not None and nonce in self._nonces

    def start(self) -> RwsServer:
        self._thread.start()
        return self

    def restart(self) -> None:
        """Simulate a controller restart: forget every session and nonce, cut open connections."""
        self.pool.clear()
        with self._lock:
            self._nonces.clear()
        self.httpd.cut_connections()

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.httpd.cut_connections()


def _make_handler(server: RwsServer) -> type[BaseHTTPRequestHandler]:
    state, cfg, pool = server.state, server.cfg, server.pool

    class Handler(BaseHTTPRequestHandler):
        server_version = "Appweb/4"  # what an IRC5 announces
        protocol_version = "HTTP/1.1"
        timeout = 30  # idle keep-alive connections are closed after this, s
        _abbcx: str | None = None

        def setup(self) -> None:
            super().setup()
            httpd = server.httpd
            with httpd.conn_lock:
                httpd.connections.add(self.connection)

        def finish(self) -> None:
            httpd = server.httpd
            with httpd.conn_lock:
                httpd.connections.discard(self.connection)
            try:
                super().finish()
            except OSError:
                pass

        def log_message(self, format: str, *args: object) -> None:  # noqa: A002
            return  # quiet: the simulator must not log credentials or flood stdout

        # -- responses ---------------------------------------------------------------------------
        def _send(
            self, code: int, body: bytes, ctype: str, extra: dict[str, str] | None = None
        ) -> None:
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

        def _send_state(
            self, states: list[dict[str, str]], extra: dict[str, str] | None = None
        ) -> None:
            if self._wants_json():
                if cfg.version == 2:
                    doc: dict[str, object] = {"_links": {"base": {"href": "/rw/"}}, "state": states}
                    ctype = "application/hal+json;v=2.0"
                else:
                    doc = {"_links": {"base": {"href": "/rw/"}}, "_embedded": {"_state": states}}
                    ctype = "application/json"
                self._send(200, json.dumps(doc).encode(), ctype, extra)
                return
            items = "".join(
                f'<li class="{s.get("_type", "")}" title="{s.get("_title", "")}">'
                + "".join(
                    f'<span class="{k}">{v}</span>' for k, v in s.items() if not k.startswith("_")
                )
                + "</li>"
                for s in states
            )
            html = (
                '<?xml version="1.0"?><html><body><div class="state"><ul>'
                f"{items}</ul></div></body></html>"
            )
            self._send(200, html.encode(), "application/xhtml+xml", extra)

        def _send_error(self, code: int, msg: str, extra: dict[str, str] | None = None) -> None:
            status = {"code": -1073445859 if code == 400 else code, "msg": msg}
            doc = {"status": status} if cfg.version == 2 else {"_embedded": {"status": status}}
            self._send(code, json.dumps(doc).encode(), "application/json", extra)

        def _challenge(self) -> None:
            if cfg.version == 2:
                header = f'Basic realm="{REALM}"'
            else:
                header = (
                    f'Digest realm="{REALM}", domain="127.0.0.1", qop="auth", '
                    f'nonce="{server.new_nonce()}", opaque="{secrets.token_hex(8)}", '
                    'algorithm="MD5", stale="FALSE"'
                )
            self._send_error(401, "Unauthorized", {"WWW-Authenticate": header})

        # -- authentication ----------------------------------------------------------------------
        def _credentials_ok(self) -> bool:
            auth = self.headers.get("Authorization", "")
            if cfg.version == 2:
                if not auth.lower().startswith("basic "):
                    return False
                try:
                    raw = base64.b64decode(auth[6:].strip(), validate=True).decode()
                except (ValueError, UnicodeDecodeError, binascii.Error):
                    return False
                user, _, pw = raw.partition(":")
                return secrets.compare_digest(user.encode(), cfg.user.encode()) and (
                    secrets.compare_digest(pw.encode(), cfg.password.encode())
                )
            d = parse_digest_header(auth)
            if not d or d.get("username") != cfg.user or not server.known_nonce(d.get("nonce")):
                return False
            if d.get("uri") != self.path:
                return False
            expected = digest_response(cfg.user, cfg.password, self.command, d["uri"], d)
            return secrets.compare_digest(expected.encode(), d.get("response", "").encode())

        def _authorize(self) -> tuple[bool, dict[str, str]]:
            """(allowed, Set-Cookie headers to send)."""
            jar = _cookies(self.headers.get("Cookie"))
            if pool.touch(jar.get("-http-session-"), jar.get("ABBCX")):
                return True, {}
            if not self.headers.get("Authorization"):
                self._challenge()
                return False, {}
            if not self._credentials_ok():
                server.count("auth_failures")
                self._challenge()
                return False, {}
            session = pool.open()
            if session is None:
                server.count("session_limit")
                self._send_error(503, SESSION_LIMIT_MSG)
                return False, {}
            cookies = {
                "Set-Cookie": f"-http-session-={session.cookie}; path=/; domain=127.0.0.1; "
                "httponly",
            }
            self._abbcx = f"ABBCX={session.abbcx}; path=/; domain=127.0.0.1; httponly"
            return True, cookies

        def end_headers(self) -> None:  # second Set-Cookie header (send_header takes one per call)
            if self._abbcx:
                self.send_header("Set-Cookie", self._abbcx)
                self._abbcx = None
            super().end_headers()

        # -- routes ------------------------------------------------------------------------------
        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            server.count("requests")
            if cfg.delay_s > 0:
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
            ctrl_path = "/rw/panel/ctrl-state" if cfg.version == 2 else "/rw/panel/ctrlstate"
            if path == ctrl_path:
                with state.lock:
                    st = {"_type": "pnl-ctrlstate", "_title": "ctrlstate",
                          "ctrlstate": state.ctrl_state}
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
                self._send_state(
                    [{"_type": "rap-data", "_title": title, "value": value}], set_cookie
                )
                return
            self._send_error(404, f"no resource {path}", set_cookie)

        def _symbol_path(self, parts: list[str]) -> tuple[str, str | None, str] | None:
            if cfg.version == 1:
                # rw/rapid/symbol/data/RAPID/task[/module]/symbol
                if parts[:5] == ["rw", "rapid", "symbol", "data", "RAPID"] and len(parts) in (7, 8):
                    rest = parts[5:]
                    if len(rest) == 3:
                        return rest[0], rest[1], rest[2]
                    return rest[0], None, rest[1]
                return None
            # rw/rapid/symbol/RAPID/task/module/symbol/data
            if parts[:4] == ["rw", "rapid", "symbol", "RAPID"] and len(parts) == 8 and (
                parts[-1] == "data"
            ):
                return parts[4], parts[5], parts[6]
            return None

    return Handler
