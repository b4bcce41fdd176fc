"""Who may command through the console: the token and the Origin check (docs/console.md).

The rules, in one place so the HTTP endpoint and the command websocket apply the same:

* Bound to a loopback address (the default, 127.0.0.1): anyone on this machine may
  command; no token unless one was given.
* Bound to any other address: a token is required for every command (generated with
  :mod:`secrets` when none is given, printed at start). Viewing stays open: the page and the
  telemetry websocket need no token (a read-only viewer).
* Always: a request that carries an ``Origin`` header (every browser request does) must
  come from the page this server served, i.e. the Origin's host:port must equal the
  ``Host`` the request was sent to. That stops another web site open in the operator's
  browser from posting commands (cross-site request forgery / websocket hijacking). On a
  loopback bind the ``Host`` must also name a loopback host, so a DNS-rebinding page whose
  name resolves to 127.0.0.1 (Origin and Host both ``evil.example``) is refused too.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from urllib.parse import urlsplit

LOOPBACK_NAMES = ("localhost", "localhost.localdomain", "ip6-localhost")
TOKEN_BYTES = 18  # 24 URL-safe characters


def is_loopback(host: str) -> bool:
    """Whether a bind address or host name is this machine's loopback.

    Parameters
    ----------
    host : str
        An IP address (``127.0.0.1``, ``::1``, ``[::1]``) or a host name.

    Returns
    -------
    bool
        True for loopback addresses and the usual loopback names; False for anything else,
        including ``0.0.0.0`` (every interface).
    """
    name = host.strip().strip("[]").lower()
    if name in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def new_token() -> str:
    """A fresh random command token.

    Returns
    -------
    str
        URL-safe text (``secrets.token_urlsafe``).
    """
    return secrets.token_urlsafe(TOKEN_BYTES)


def token_ok(expected: str | None, given: str | None) -> bool:
    """Whether a command's token is good (constant-time comparison).

    Parameters
    ----------
    expected : str or None
        The console's token; None when no token is required.
    given : str or None
        The token the request carried.

    Returns
    -------
    bool
        True when no token is required or the two match.
    """
    if expected is None:
        return True
    if not given:
        return False
    return hmac.compare_digest(expected.encode(), given.encode())


def _host_port(netloc: str, default_port: int | None) -> tuple[str, int | None]:
    parts = urlsplit("//" + netloc)
    try:
        port = parts.port
    except ValueError:
        return netloc.lower(), None
    return (parts.hostname or "").lower(), port if port is not None else default_port


def origin_ok(origin: str | None, host_header: str | None, loopback_bind: bool) -> bool:
    """Whether a request's Origin is the console's own page (module notes).

    Parameters
    ----------
    origin : str or None
        The ``Origin`` header (None when absent: not a browser, e.g. a script; the token
        rule still applies to it).
    host_header : str or None
        The ``Host`` header the request was sent to.
    loopback_bind : bool
        The console listens on a loopback address only: the Host must then be a loopback name.

    Returns
    -------
    bool
        True when the request may go on.
    """
    if host_header is None:
        return origin is None
    host, port = _host_port(host_header, 80)
    if loopback_bind and not is_loopback(host):
        return False  # DNS rebinding: some name that resolves to 127.0.0.1
    if origin is None:
        return True
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return False  # "null" (sandboxed frames, file://) and the like
    default = 443 if parts.scheme == "https" else 80
    return _host_port(parts.netloc, default) == (host, port)


__all__ = ["is_loopback", "new_token", "origin_ok", "token_ok"]
