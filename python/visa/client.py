"""A plain gRPC client of the audit server, over the modules that protoc (with grpc_python_plugin)
generates from proto/visa/v1/*.proto at build time (importable as visa.v1.<name>_pb2 / _pb2_grpc).
It needs grpcio and those modules only, not the C++ extension visa._core. For scripts that
inspect audits; a training loop reads them through visa.AuditSource.from_server (the C++
fetcher, with its cache and prefetch).

    from visa.client import Client, to_dict
    with Client("localhost:50051", token_file="reader.token") as c:   # or $VISA_TOKEN
        r = c.get_audit("6dd2cbf4...")           # a visa.v1 AuditRecord message, or None
        found, missing = c.batch_get_audits(keys)   # any number of keys
        by_key = c.get_audits(keys)             # {key: record or None}, matched by instance
        for r in c.list_audits(scene_token="..."):  # every page of ListAudits, one by one
            ...
        print(to_dict(c.stats())["overall"])   # the paper's diagnostics (visa stats)
        for p in c.watch_progress(interval=1.0):   # Progress messages until the stream ends
            print(p.done, p.pending)

A read by instance key returns the instance's chosen audit, whose crop.audit_key may name one of
its views ("X#v2" for instance "X", re-audited from its next view): match returned records to
the keys asked for with instance_key(record.crop.audit_key), or let get_audits do it (what the
C++ trainer's fetcher does).

The address is `address`, else $VISA_SERVER. The token (`token`, else the first non-comment line
of `token_file`, else $VISA_TOKEN) goes in
every call as "authorization: Bearer <token>". TLS when `tls_ca` is given (mutual TLS with
`tls_cert` and `tls_key`). Messages of up to 16 MiB are received (the server's limit). Every
call has a deadline (`timeout` seconds). Errors are visa.Error subclasses (visa.errors):
Unauthenticated for a bad token, Unavailable without a server, InvalidArgument naming the
field, each with the server's message and what to do next.
"""

import importlib
import os
import pkgutil
from typing import Dict, Iterable, Iterator, List, Optional, Tuple

import grpc
from google.protobuf import json_format

import visa.v1 as _v1
from visa import errors

__all__ = ["Client", "instance_key", "to_dict"]

BATCH_GET_MAX_KEYS = 1024  # the server's limit per BatchGetAudits call
MAX_MESSAGE_BYTES = 16 << 20  # the server's send and receive limit (audit/limits.h)
MAX_VIEWS = 8  # view ranks 0..7 (core/view_key.h)


def to_dict(message) -> dict:
    """A message as a dict with the proto field names (enums by name; absent optional fields
    stay absent; int64 values are strings, as in protobuf's JSON mapping)."""
    return json_format.MessageToDict(message, preserving_proto_field_name=True)


def instance_key(audit_key: str) -> str:
    """The instance's key of an audit key: the key without its view suffix "#v<k>" (k in 1..7,
    one digit, with something before it; "X#v2" -> "X"), any other key as it is. The rule of
    core/view_key.h's InstanceKeyOfKey (tests check the two agree)."""
    if len(audit_key) < 4:
        return audit_key
    digit = audit_key[-1]
    if not ("1" <= digit <= str(MAX_VIEWS - 1)) or audit_key[-3:-1] != "#v":
        return audit_key
    return audit_key[:-3]


def read_token(token: Optional[str] = None, token_file: Optional[str] = None) -> Tuple[str, str]:
    """(token, where it came from): `token`, else the first line of `token_file` that is not
    blank or a '#' comment, else $VISA_TOKEN, else "" (no token). InvalidArgument when the
    file cannot be read or holds no token, or $VISA_TOKEN is set but empty."""
    if token:
        return token, "token="
    if token_file:
        try:
            text = open(os.fspath(token_file), encoding="utf-8").read()
        except OSError as e:
            raise errors.InvalidArgument(
                f"token_file: cannot read {token_file} ({e.strerror})") from None
        for line in text.splitlines():
            line = line.strip(" \t\r")
            if line and not line.startswith("#"):
                return line, f"token_file {token_file}"
        raise errors.InvalidArgument(f"token_file: {token_file} holds no token")
    if "VISA_TOKEN" in os.environ:
        t = os.environ["VISA_TOKEN"].strip(" \t\r")
        if not t:
            raise errors.InvalidArgument("$VISA_TOKEN: empty")
        return t, "$VISA_TOKEN"
    return "", ""


def _generated_modules():
    for info in pkgutil.iter_modules(_v1.__path__):
        if info.name.endswith("_pb2_grpc"):
            yield importlib.import_module(f"visa.v1.{info.name}")


def _read_pem(path: Optional[str], what: str) -> Optional[bytes]:
    if not path:
        return None
    try:
        return open(os.fspath(path), "rb").read()
    except OSError as e:
        raise errors.InvalidArgument(f"{what}: cannot read {path} ({e.strerror})") from None


class Client:
    """One channel to a server; `stub(service)` gives the generated stub of any visa.v1 service.
    Safe to use from several threads (one gRPC channel); not across a fork."""

    def __init__(self, address: Optional[str] = None, timeout: float = 30.0, credentials=None,
                 token: Optional[str] = None, *, token_file: Optional[str] = None,
                 tls_ca: Optional[str] = None, tls_cert: Optional[str] = None,
                 tls_key: Optional[str] = None, tls_server_name: Optional[str] = None,
                 max_message_bytes: int = MAX_MESSAGE_BYTES) -> None:
        address = errors.server_address(address)
        if "://" in address:
            raise errors.InvalidArgument(
                f"address: give host:port (e.g. 127.0.0.1:50051), not a URL: '{address}'")
        if ":" not in address:
            raise errors.InvalidArgument(f"address: expected host:port, got '{address}'")
        if not timeout > 0:
            raise errors.InvalidArgument(f"timeout: must be positive, got {timeout}")
        if bool(tls_cert) != bool(tls_key):
            raise errors.InvalidArgument("tls_cert and tls_key: give both (mutual TLS) or neither")
        if (tls_cert or tls_server_name) and not tls_ca:
            raise errors.InvalidArgument(
                "tls_ca: needed with tls_cert/tls_key/tls_server_name (the CA that signed the "
                "server's certificate)")
        self.address = address
        self.timeout = float(timeout)
        self._token, self._token_origin = read_token(token, token_file)
        self.metadata = (("authorization", f"Bearer {self._token}"),) if self._token else ()
        options = [("grpc.max_receive_message_length", int(max_message_bytes)),
                   ("grpc.max_send_message_length", int(max_message_bytes))]
        if tls_server_name:
            options.append(("grpc.ssl_target_name_override", tls_server_name))
        if credentials is None and tls_ca:
            credentials = grpc.ssl_channel_credentials(
                root_certificates=_read_pem(tls_ca, "tls_ca"),
                private_key=_read_pem(tls_key, "tls_key"),
                certificate_chain=_read_pem(tls_cert, "tls_cert"))
        self._tls = credentials is not None
        if credentials is None:
            self._channel = grpc.insecure_channel(address, options=options)
        else:
            self._channel = grpc.secure_channel(address, credentials, options=options)
        self._stubs: Dict[str, object] = {}

    def __repr__(self) -> str:
        tls = "TLS" if self._tls else "plaintext"
        token = f"token from {self._token_origin}" if self._token else "no token"
        return f"<visa.client.Client {self.address} ({tls}, {token}, timeout={self.timeout:g}s)>"

    def _error(self, e: grpc.RpcError) -> errors.Error:
        """The visa.Error of a failed call, with what to do next where gRPC's words do not say
        it (the rules of client/audit_client.cc)."""
        code = e.code().name if e.code() is not None else "UNKNOWN"
        said = e.details() or ""
        step = None
        if code == "UNAVAILABLE":
            if any(w in said for w in ("DNS", "resolve", "C-ares")):
                step = (f"the host of '{self.address}' does not resolve; give host:port "
                        "(e.g. 127.0.0.1:50051)")
            elif any(w in said for w in ("failed to connect", "Connection refused",
                                         "connections to all backends failing")):
                step = f"nothing answers at {self.address}; is `visa serve` running there?"
        elif code == "UNAUTHENTICATED":
            how = "token=, token_file= or $VISA_TOKEN"
            if not self._token:
                step = f"no token was sent: give one with {how}"
            else:
                step = (f"the token from {self._token_origin} is not in the server's tokens "
                        "files: add it to the reader, writer or admin tokens file of `visa "
                        f"serve` and restart the server, or give another with {how}")
        elif code == "RESOURCE_EXHAUSTED" and "message larger than max" in said:
            step = "ask for fewer keys per call, or raise max_message_bytes on both sides"
        text = f"audit server {self.address}: {code}: {said}"
        if step:
            text += f"; {step}"
        cls = errors._BY_CODE.get(code, errors.Error)
        return cls(text, code=code, server_message=said, next_step=step, address=self.address)

    def _call(self, method, request, timeout: Optional[float] = None):
        try:
            return method(request, timeout=timeout or self.timeout, metadata=self.metadata)
        except grpc.RpcError as e:
            raise self._error(e) from None

    def stub(self, service: str):
        """The stub of visa.v1.<service> (e.g. "MetaService"); its calls raise grpc.RpcError
        (wrap them in call() for visa errors and the default deadline)."""
        if service not in self._stubs:
            for module in _generated_modules():
                cls = getattr(module, f"{service}Stub", None)
                if cls is not None:
                    self._stubs[service] = cls(self._channel)
                    break
            else:
                raise errors.InvalidArgument(f"service {service!r}: not in proto/visa/v1")
        return self._stubs[service]

    def call(self, service: str, method: str, request, timeout: Optional[float] = None):
        """Any unary RPC: stub(service).<method>(request) with the token, the default deadline
        and visa errors."""
        return self._call(getattr(self.stub(service), method), request, timeout)

    def version(self) -> dict:
        """The server's VersionInfo (visa.v1.MetaService/GetVersion) as a dict: the project
        version, the git revision it was built from and its library versions (what `visa
        version` prints)."""
        from visa.v1 import version_pb2

        reply = self.call("MetaService", "GetVersion", version_pb2.GetVersionRequest())
        return to_dict(reply.version_info)

    def get_audit(self, key: str):
        """The AuditRecord message of `key`, or None when the bank has no audit for it."""
        from visa.v1 import audit_service_pb2 as pb

        try:
            return self.call("AuditService", "GetAudit", pb.GetAuditRequest(audit_key=key)).record
        except errors.NotFound:
            return None

    @staticmethod
    def _view(view: str):
        from visa.v1 import audit_service_pb2 as pb

        views = {"full": pb.AUDIT_VIEW_FULL, "training": pb.AUDIT_VIEW_TRAINING}
        if view not in views:
            raise errors.InvalidArgument(f"view: {view!r} is not 'full' or 'training'")
        return views[view]

    def batch_get_audits(self, keys: Iterable[str], view: str = "full") -> Tuple[list, List[str]]:
        """(records, missing): the AuditRecord messages of the keys that have one and the keys
        that have none, both in request order; in calls of at most 1024 keys. view="training"
        asks for the fields trainers read only (visa.v1.AuditView, about a sixth of the
        bytes)."""
        from visa.v1 import audit_service_pb2 as pb

        v = self._view(view)
        keys = list(keys)
        found, missing = [], []
        for i in range(0, len(keys), BATCH_GET_MAX_KEYS):
            reply = self.call("AuditService", "BatchGetAudits", pb.BatchGetAuditsRequest(
                audit_keys=keys[i:i + BATCH_GET_MAX_KEYS], view=v))
            found.extend(reply.records)
            missing.extend(reply.missing_keys)
        return found, missing

    def get_audits(self, keys: Iterable[str], view: str = "full") -> dict:
        """{key: record or None} for the keys asked for (batch_get_audits underneath). A record
        is matched to the key it answers: its crop.audit_key, or that key's instance_key (an
        instance key gives the instance's chosen audit, which may be one of its views)."""
        keys = list(keys)
        found, _ = self.batch_get_audits(keys, view=view)
        out = {}
        records = iter(found)  # the found ones, in request order
        pending = next(records, None)
        for key in keys:
            if pending is not None and key in (pending.crop.audit_key,
                                               instance_key(pending.crop.audit_key)):
                out[key] = pending
                pending = next(records, None)
            else:
                out.setdefault(key, None)
        return out

    def list_audits(self, *, scene_token: str = "", sample_token: str = "",
                    status: Optional[str] = None, object_class: Optional[str] = None,
                    annotation_class: Optional[str] = None, page_size: int = 0,
                    limit: int = 0, view: str = "full", page_token: str = "",
                    timeout: Optional[float] = None) -> Iterator:
        """The matching AuditRecord messages in key order, page after page of ListAudits (one
        stream; `timeout` is the deadline of the whole stream, default 10x the call timeout).
        status: "valid", "repaired" or "invalid"; object_class / annotation_class: a class
        name ("car"). `self.next_page_token` holds where the last page ended ("" at the end):
        a later call with page_token= resumes there."""
        from visa.v1 import audit_service_pb2 as pb

        req = pb.ListAuditsRequest(scene_token=scene_token, sample_token=sample_token,
                                   page_size=page_size, page_token=page_token, limit=limit,
                                   view=self._view(view))
        if status is not None:
            req.status = _enum(pb.AuditStatus, "AUDIT_STATUS_", status, "status")
        if object_class is not None:
            req.object_class = _enum(pb.ObjectClass, "OBJECT_CLASS_", object_class,
                                     "object_class")
        if annotation_class is not None:
            req.annotation_class = _enum(pb.ObjectClass, "OBJECT_CLASS_", annotation_class,
                                         "annotation_class")
        stream = self.stub("AuditService").ListAudits(
            req, timeout=timeout or 10 * self.timeout, metadata=self.metadata)
        self.next_page_token = page_token
        try:
            for page in stream:
                self.next_page_token = page.next_page_token
                yield from page.records
        except grpc.RpcError as e:
            raise self._error(e) from None

    def stats(self):
        """The server's GetStatsResponse message: queue counts and the paper's diagnostic
        tables."""
        from visa.v1 import audit_service_pb2 as pb

        return self.call("AuditService", "GetStats", pb.GetStatsRequest())

    def progress(self):
        """The server's Progress message (pending, leased, done, failed, rate, ETA)."""
        from visa.v1 import audit_service_pb2 as pb

        return self.call("AuditService", "GetProgress", pb.GetProgressRequest()).progress

    def watch_progress(self, interval: float = 1.0, timeout: Optional[float] = None) -> Iterator:
        """Progress messages every `interval` seconds (at least 0.1) until the caller stops
        iterating, the server ends the stream, or `timeout` seconds pass (then the iteration
        just ends). Stop early with `break`: the stream is cancelled."""
        from visa.v1 import audit_service_pb2 as pb

        stream = self.stub("AuditService").WatchProgress(
            pb.WatchProgressRequest(interval_ms=max(100, int(interval * 1000))),
            timeout=timeout, metadata=self.metadata)
        try:
            for update in stream:
                yield update.progress
        except grpc.RpcError as e:
            if e.code() != grpc.StatusCode.DEADLINE_EXCEEDED or timeout is None:
                raise self._error(e) from None
        finally:
            stream.cancel()

    def close(self) -> None:
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _enum(enum, prefix: str, name: str, field: str) -> int:
    full = prefix + name.upper()
    try:
        return enum.Value(full)
    except ValueError:
        known = sorted(n[len(prefix):].lower() for n in enum.keys()
                       if not n.endswith("UNSPECIFIED"))
        raise errors.InvalidArgument(f"{field}: {name!r} is not one of {known}") from None
