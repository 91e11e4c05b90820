"""Robot Web Services client: one authenticated session, reused (RWS 1.0 digest / RWS 2.0 basic).

The controller's session pool is small; a poller that logs in on every request locks everyone out.
``requests.Session`` keeps the ``-http-session-`` and ``ABBCX`` cookies, so after the first digest
handshake every poll rides on the same session; after a controller restart the cookies are rejected
with 401 and the digest handshake runs again (re-authentication), still one session at a time.
Credentials are never logged.
"""

from __future__ import annotations

from typing import Any

import requests
from requests.auth import AuthBase, HTTPBasicAuth, HTTPDigestAuth


class RwsError(Exception):
    """The controller answered with an error (message carries its status)."""


class RwsAuthError(RwsError):
    """401: wrong user or password."""


class RwsUnavailable(RwsError):
    """503, timeout or connection failure: try again later (with backoff)."""


def parse_rapid_bool(literal: str) -> bool:
    text = literal.strip().upper()
    if text not in ("TRUE", "FALSE"):
        raise RwsError(f"not a RAPID bool literal: {literal!r}")
    return text == "TRUE"


def parse_rapid_num(literal: str) -> float:
    try:
        return float(literal.strip())
    except ValueError:
        raise RwsError(f"not a RAPID num literal: {literal!r}") from None


class RwsClient:
    """Read RAPID symbols and controller state over RWS (``version`` 1: IRC5, 2: OmniCore)."""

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
        self._auth: AuthBase = (
            HTTPDigestAuth(user, password) if version == 1 else HTTPBasicAuth(user, password)
        )
        self._session = requests.Session()
        self._session.verify = verify
        if version == 2:
            self._session.headers["Accept"] = "application/hal+json;v=2.0"
        self.requests_sent = 0

    # -- plumbing ----------------------------------------------------------------------------------
    def _get(self, path: str) -> dict[str, Any]:
        url = f"{self.base_url}/{path.lstrip('/')}"
        params = {"json": "1"} if self.version == 1 else None
        self.requests_sent += 1
        try:
            res = self._session.get(url, params=params, auth=self._auth, timeout=self.timeout_s)
        except (requests.Timeout, requests.ConnectionError) as err:
            raise RwsUnavailable(f"GET {path}: {type(err).__name__}") from None
        if res.status_code == 401:
            raise RwsAuthError(f"GET {path}: 401 Unauthorized (check the RWS user and password)")
        if res.status_code == 503:
            raise RwsUnavailable(f"GET {path}: 503 Service Unavailable ({_status_msg(res)})")
        if res.status_code == 204:
            return {}
        if res.status_code != 200:
            raise RwsError(f"GET {path}: HTTP {res.status_code} ({_status_msg(res)})")
        try:
            doc = res.json()
        except ValueError:
            raise RwsError(f"GET {path}: response is not JSON") from None
        if not isinstance(doc, dict):
            raise RwsError(f"GET {path}: unexpected JSON {type(doc).__name__}")
        return doc

    def _states(self, doc: dict[str, Any]) -> list[dict[str, Any]]:
        states = doc.get("state") if self.version == 2 else doc.get("_embedded", {}).get("_state")
        if not isinstance(states, list) or not states or not isinstance(states[0], dict):
            raise RwsError("response without a state list")
        return states

    # -- API -----------------------------------------------------------------------------------------
    def symbol_path(self, task: str, module: str, symbol: str) -> str:
        if self.version == 2:
            return f"rw/rapid/symbol/RAPID/{task}/{module}/{symbol}/data"
        return f"rw/rapid/symbol/data/RAPID/{task}/{module}/{symbol}"

    def read_symbol(self, task: str, module: str, symbol: str) -> str:
        """The RAPID literal text of a data symbol (``"TRUE"``, ``"50"``, ...)."""
        state = self._states(self._get(self.symbol_path(task, module, symbol)))[0]
        value = state.get("value")
        if not isinstance(value, str):
            raise RwsError(f"symbol {task}/{module}/{symbol}: no value in response")
        return value

    def execution_state(self) -> str:
        return str(self._states(self._get("rw/rapid/execution"))[0].get("ctrlexecstate", ""))

    def controller_state(self) -> str:
        path = "rw/panel/ctrl-state" if self.version == 2 else "rw/panel/ctrlstate"
        return str(self._states(self._get(path))[0].get("ctrlstate", ""))

    def logout(self) -> None:
        try:
            self._get("logout")
        except RwsError:
            pass

    def close(self) -> None:
        self.logout()
        self._session.close()


def _status_msg(res: requests.Response) -> str:
    try:
        return str(res.json()["_embedded"]["status"]["msg"])
    except (ValueError, KeyError, TypeError):
        return res.reason or ""
