"""The errors of the visa package: one hierarchy for the gRPC client (visa.client.Client) and the
audit sources (visa.AuditSource), pure Python, so that it imports without the C++ extension.

    try:
        audits = visa.AuditSource.from_server("audit-host:50051", token_file="reader.token")
    except visa.Unauthenticated as e:
        print(e.code, e.server_message, e.next_step)

Each class also derives from the builtin error a caller would catch without knowing the package:
NotFound is a KeyError, Unauthenticated and PermissionDenied PermissionErrors,
InvalidArgument and FailedPrecondition ValueErrors, Unavailable a ConnectionError. str(e) is
the whole message: where (the server's address), the gRPC code's name, the server's words and
what to do next.
"""

import os
import re
from typing import Optional

__all__ = ["Error", "FailedPrecondition", "InvalidArgument", "NotFound", "PermissionDenied",
           "Unauthenticated", "Unavailable", "from_status", "server_address"]


class Error(Exception):
    """A failed call of the audit service or of an audit source.

    code: the gRPC status code's name ("UNAVAILABLE", ...); server_message: what the server (or
    gRPC) said; next_step: what to do about it, or None when the message says it already;
    address: the server's host:port, or None for a local source."""

    code = "UNKNOWN"

    def __init__(self, message: str, *, code: Optional[str] = None,
                 server_message: Optional[str] = None, next_step: Optional[str] = None,
                 address: Optional[str] = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code
        self.server_message = message if server_message is None else server_message
        self.next_step = next_step
        self.address = address

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class NotFound(Error, KeyError):
    code = "NOT_FOUND"


class Unauthenticated(Error, PermissionError):
    code = "UNAUTHENTICATED"


class PermissionDenied(Error, PermissionError):
    code = "PERMISSION_DENIED"


class InvalidArgument(Error, ValueError):
    code = "INVALID_ARGUMENT"


class FailedPrecondition(Error, ValueError):
    code = "FAILED_PRECONDITION"


class Unavailable(Error, ConnectionError):
    """The server cannot be reached, is draining, or did not answer in time
    (UNAVAILABLE, DEADLINE_EXCEEDED): retry."""

    code = "UNAVAILABLE"


_BY_CODE = {
    "NOT_FOUND": NotFound,
    "UNAUTHENTICATED": Unauthenticated,
    "PERMISSION_DENIED": PermissionDenied,
    "INVALID_ARGUMENT": InvalidArgument,
    "OUT_OF_RANGE": InvalidArgument,
    "FAILED_PRECONDITION": FailedPrecondition,
    "UNAVAILABLE": Unavailable,
    "DEADLINE_EXCEEDED": Unavailable,
}


def _split_next_step(code: str, text: str):
    """(server's words, next step) of a message in the C++ client's form: for UNAUTHENTICATED
    "<server's words>; <next step>", for UNAVAILABLE "<next step> (<gRPC's words>)"."""
    if code == "UNAUTHENTICATED" and "; " in text:
        said, step = text.split("; ", 1)
        return said, step
    if code == "UNAVAILABLE" and text.endswith(")"):
        depth = 0  # the "(" that the last ")" closes
        for i in range(len(text) - 1, 0, -1):
            depth += {")": 1, "(": -1}.get(text[i], 0)
            if depth == 0:
                if text[i - 1] == " ":
                    return text[i + 1:-1], text[:i - 1]
                break
    return text, None


def from_status(code: str, message: str, address: Optional[str] = None) -> Error:
    """The error of a status: its class by code name, the message as given (for a server's
    error, "audit server HOST:PORT: CODE: <server's words>[; <next step>]")."""
    m = re.match(r"audit server (\S+): " + re.escape(code) + ": ", message)
    if m:
        address = address or m.group(1)
    body = message[m.end():] if m else message
    said, step = _split_next_step(code, body)
    cls = _BY_CODE.get(code, Error)
    return cls(message, code=code, server_message=said, next_step=step, address=address)


def server_address(address: Optional[str]) -> str:
    """The audit server's host:port: `address` when given, else $VISA_SERVER (what the `visa`
    commands take as the default of --server). InvalidArgument when neither is there."""
    if address:
        return str(address)
    env = os.environ.get("VISA_SERVER", "").strip()
    if env:
        return env
    raise InvalidArgument("address: give the audit server's host:port (e.g. 127.0.0.1:50051) "
                          "or set $VISA_SERVER")
