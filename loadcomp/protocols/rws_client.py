"""Robot Web Services client: one authenticated session, reused (RWS 1.0 digest / RWS 2.0 basic).

The controller's session pool is small; a poller that logs in on every request locks everyone out.
``requests.Session`` keeps the ``-http-session-`` and ``ABBCX`` cookies, so after the first digest
handshake every poll rides on the same session (and on one keep-alive TCP connection); after a
controller restart the cookies are refused with 401 and the digest handshake runs again
(re-authentication, counted in ``logins``), still one session at a time. Credentials are never
logged nor put in an exception message.

RWS 1.0 (IRC5, RobotWare 6): HTTP, Digest (MD5), ``?json=1``, JSON ``_embedded._state``, RAPID
data at ``/rw/rapid/symbol/data/RAPID/{task}/{module}/{symbol}``, controller state
``/rw/panel/ctrlstate``.
RWS 2.0 (OmniCore, RobotWare 7): HTTPS, Basic, ``Accept: application/hal+json;v=2.0``, top-level
``state`` list, RAPID data at ``/rw/rapid/symbol/RAPID/{task}/{module}/{symbol}/data``, controller
state ``/rw/panel/ctrl-state``.

The response parsers (:func:`states_of`, :func:`symbol_value`, the RAPID literal parsers) are pure
functions that raise only :class:`RwsError`, whatever the controller sends.
"""

from __future__ import annotations

import math
from typing import Any

import requests
from requests.auth import AuthBase, HTTPBasicAuth, HTTPDigestAuth

SESSION_COOKIE = "-http-session-"
MAX_LITERAL = 4096


class RwsError(Exception):
    """The controller answered with an error or something unusable (message carries why)."""


class RwsAuthError(RwsError):
    """401 after the authentication handshake: wrong user or password."""


class RwsUnavailable(RwsError):
    """503, timeout, connection or TLS failure: try again later (with backoff)."""


class RwsSessionLimit(RwsUnavailable):
    """503 on login: the controller's session pool is full."""


# -- RAPID literals --------------------------------------------------------------------------------
def parse_rapid_bool(literal: object) -> bool:
    """``TRUE``/``FALSE`` (any case, surrounding blanks allowed) → bool; RwsError otherwise."""
    if not isinstance(literal, str) or len(literal) > MAX_LITERAL:
        raise RwsError(f"not a RAPID bool literal: {_short(literal)}")
    text = literal.strip().upper()
    if text not in ("TRUE", "FALSE"):
        raise RwsError(f"not a RAPID bool literal: {_short(literal)}")
    return text == "TRUE"


def parse_rapid_num(literal: object) -> float:
    """A RAPID ``num``/``dnum`` literal (``50``, ``-1.5``, ``1.2E+02``) → float; RwsError otherwise.

    RAPID has no infinities or NaN: those, and anything else ``float`` would accept but RAPID does
    not print (``inf``, ``1_000``, hex), are errors.
    """
    if not isinstance(literal, str) or len(literal) > MAX_LITERAL:
        raise RwsError(f"not a RAPID num literal: {_short(literal)}")
    text = literal.strip()
    if not text or any(c not in "0123456789+-.eE" for c in text):
        raise RwsError(f"not a RAPID num literal: {_short(literal)}")
    try:
        value = float(text)
    except ValueError:
        raise RwsError(f"not a RAPID num literal: {_short(literal)}") from None
    if not math.isfinite(value):
        raise RwsError(f"RAPID num literal out of range: {_short(literal)}")
    return value


def parse_rapid_int(literal: object) -> int:
    """A RAPID num holding a whole number (``60``, ``60.0``) → int; RwsError otherwise."""
    value = parse_rapid_num(literal)
    if value != math.floor(value) or abs(value) > 2**31 - 1:
        raise RwsError(f"not a whole RAPID num in int32 range: {_short(literal)}")
    return int(value)


def parse_rapid_string(literal: object) -> str:
    """A RAPID ``string`` literal (``"text"``, quotes doubled inside, ``\\\\`` escapes) → str."""
    if not isinstance(literal, str) or len(literal) > MAX_LITERAL:
        raise RwsError(f"not a RAPID string literal: {_short(literal)}")
    text = literal.strip()
    if len(text) < 2 or text[0] != '"' or text[-1] != '"':
        raise RwsError(f"not a RAPID string literal: {_short(literal)}")
    body = text[1:-1]
    out: list[str] = []
    i = 0
    while i < len(body):
        c = body[i]
        if c == '"':
            if body[i + 1 : i + 2] != '"':
                raise RwsError(f"unescaped quote in RAPID string literal: {_short(literal)}")
            out.append('"')
            i += 2
            continue
        if c == "\\":
            if body[i + 1 : i + 2] == "\\":
                out.append("\\")
                i += 2
                continue
            code = body[i + 1 : i + 3]
            if len(code) == 2 and all(h in "0123456789abcdefABCDEF" for h in code):
                out.append(chr(int(code, 16)))
                i += 3
                continue
            raise RwsError(f"bad escape in RAPID string literal: {_short(literal)}")
        out.append(c)
        i += 1
    return "".join(out)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# -- JSON responses --------------------------------------------------------------------------------
def states_of(doc: object, version: int) -> list[dict[str, Any]]:
    """The state list of a response: ``_embedded._state`` (RWS 1.0) or ``state`` (RWS 2.0)."""
    if not isinstance(doc, dict):
        raise RwsError(f"response is a JSON {type(doc).__name__}, not an object")
    if version == 2:
        states = doc.get("state")
    else:
        embedded = doc.get("_embedded")
        states = embedded.get("_state") if isinstance(embedded, dict) else None
    if not isinstance(states, list) or not states or not all(isinstance(s, dict) for s in states):
        raise RwsError("response without a state list")
    return states


def state_field(doc: object, version: int, name: str) -> str:
    """A text field of the first state (``ctrlexecstate``, ``ctrlstate``, ``value``, ...)."""
    value = states_of(doc, version)[0].get(name)
    if not isinstance(value, str):
        raise RwsError(f"response state without a text field {name!r}")
    if len(value) > MAX_LITERAL:
        raise RwsError(f"response field {name!r} of {len(value)} characters")
    return value


def symbol_value(doc: object, version: int) -> str:
    """The RAPID literal text of a ``rap-data`` response."""
    return state_field(doc, version, "value")


def status_message(doc: object) -> str:
    """``_embedded.status.msg`` (RWS 1.0) / ``status.msg`` (RWS 2.0) of an error body, or ''."""
    if not isinstance(doc, dict):
        return ""
    for holder in (doc.get("_embedded"), doc):
        if isinstance(holder, dict):
            status = holder.get("status")
            if isinstance(status, dict):
                msg = status.get("msg")
                return msg[:200] if isinstance(msg, str) else ""
    return ""


class RwsClient:
    """Read RAPID symbols and controller state over RWS (``version`` 1: IRC5, 2: OmniCore).

    ``timeout_s``: connect and read timeout per request, s. ``verify``: TLS verification for
    RWS 2.0 (True: system CAs; a path: that CA bundle; False: none). Counters: ``requests_sent``
    (HTTP requests including authentication round trips), ``logins`` (sessions the controller
    opened for us: first login and every re-authentication).
    """

    def __init__(
        self,
        base_url: str,
        user: str,
        password: str,
        *,
        version: int = 1,
        timeout_s: float = 1.0,
        verify: bool | str = True,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.version = version
        self.timeout_s = timeout_s
        self._user = user
        self._auth: AuthBase = self._make_auth(user, password)
        self._session = requests.Session()
        self._verify = verify  # passed per request: REQUESTS_CA_BUNDLE must not override it
        if version == 2:
            self._session.headers["Accept"] = "application/hal+json;v=2.0"
        self.requests_sent = 0
        self.logins = 0

    def _make_auth(self, user: str, password: str) -> AuthBase:
        if self.version == 1:
            return HTTPDigestAuth(user, password)
        return HTTPBasicAuth(user, password)

    def set_password(self, password: str) -> None:
        """Use new credentials from the next request on (the session cookies are kept)."""
        self._auth = self._make_auth(self._user, password)

    # -- plumbing ----------------------------------------------------------------------------------
    def _get(self, path: str) -> object:
        url = f"{self.base_url}/{path.lstrip('/')}"
        params = {"json": "1"} if self.version == 1 else None
        self.requests_sent += 1
        try:
            res = self._session.get(url, params=params, auth=self._auth,
                                    timeout=self.timeout_s, verify=self._verify)
        except requests.exceptions.SSLError as err:
            raise RwsUnavailable(f"GET {path}: TLS failure ({_tls_reason(err)})") from None
        except (requests.Timeout, requests.ConnectionError) as err:
            raise RwsUnavailable(f"GET {path}: {type(err).__name__}") from None
        except requests.RequestException as err:
            raise RwsError(f"GET {path}: {type(err).__name__}") from None
        with res:
            self.requests_sent += len(res.history)
            if SESSION_COOKIE in res.headers.get("Set-Cookie", ""):
                self.logins += 1
            return self._check(path, res)

    def _check(self, path: str, res: requests.Response) -> object:
        doc = _json_or_none(res)
        if res.status_code == 401:
            raise RwsAuthError(f"GET {path}: 401 Unauthorized (check the RWS user and password)")
        if res.status_code == 503:
            msg = status_message(doc) or res.reason or ""
            cls = RwsSessionLimit if "session" in msg.lower() else RwsUnavailable
            raise cls(f"GET {path}: 503 Service Unavailable ({msg})")
        if res.status_code == 204:
            return {}
        if res.status_code != 200:
            raise RwsError(f"GET {path}: HTTP {res.status_code} ({status_message(doc)})")
        if doc is None:
            raise RwsError(f"GET {path}: response is not JSON")
        return doc

    # -- API ---------------------------------------------------------------------------------------
    def symbol_path(self, task: str, module: str | None, symbol: str) -> str:
        """URL path of a RAPID data symbol (``module`` None: the task-global form, RWS 1.0)."""
        if self.version == 2:
            return f"rw/rapid/symbol/RAPID/{task}/{module}/{symbol}/data"
        if module is None:
            return f"rw/rapid/symbol/data/RAPID/{task}/{symbol}"
        return f"rw/rapid/symbol/data/RAPID/{task}/{module}/{symbol}"

    def read_symbol(self, task: str, module: str | None, symbol: str) -> str:
        """The RAPID literal text of a data symbol (``"TRUE"``, ``"50"``, ...)."""
        return symbol_value(self._get(self.symbol_path(task, module, symbol)), self.version)

    def execution_state(self) -> str:
        """RAPID execution state: ``running`` | ``stopped``."""
        return state_field(self._get("rw/rapid/execution"), self.version, "ctrlexecstate")

    def controller_state(self) -> str:
        """Controller state: ``motoron`` | ``motoroff`` | ``guardstop`` | ``emergencystop`` | ..."""
        path = "rw/panel/ctrl-state" if self.version == 2 else "rw/panel/ctrlstate"
        return state_field(self._get(path), self.version, "ctrlstate")

    def logout(self) -> None:
        """``GET /logout``: give the session back to the controller's pool (errors ignored)."""
        try:
            self._get("logout")
        except RwsError:
            pass
        self._session.cookies.clear()

    def close(self) -> None:
        self.logout()
        self._session.close()


def _json_or_none(res: requests.Response) -> object:
    if not res.content:
        return None
    try:
        return res.json()
    except (ValueError, RecursionError):
        return None


def _tls_reason(err: Exception) -> str:
    text = str(err)
    for hint in ("CERTIFICATE_VERIFY_FAILED", "hostname mismatch", "WRONG_VERSION_NUMBER"):
        if hint in text:
            return hint
    return type(err).__name__
