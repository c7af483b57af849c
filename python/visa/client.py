"""A plain gRPC client of the audit server, over the modules that protoc (with grpc_python_plugin)
generates from proto/visa/v1/*.proto at build time (importable as visa.v1.<name>_pb2 / _pb2_grpc).
For scripts that inspect audits; a training loop reads them through visa.AuditSource.from_server
(the C++ fetcher, with its cache and prefetch).

    from visa.client import Client, to_dict
    with Client("localhost:50051", token=open("reader.token").read().strip()) as c:
        r = c.get_audit("6dd2cbf4...")           # a visa.v1 AuditRecord message, or None
        print(r.audit.object_class, r.audit.HasField("reliability") and r.audit.reliability)
        found, missing = c.batch_get_audits(keys)   # any number of keys
        by_key = c.get_audits(keys)             # {key: record or None}, matched by instance
        print(to_dict(c.stats())["overall"])   # the paper's diagnostics (visa stats)
    # Any RPC of the generated stubs: c.stub("AuditService").ListAudits(..., metadata=c.metadata)

A read by instance key returns the instance's chosen audit, whose crop.audit_key may name one of
its views ("X#v2" for instance "X", re-audited from its next view): match returned records to
the keys asked for with instance_key(record.crop.audit_key), or let get_audits do it (what the
C++ trainer's fetcher does).

The token goes in every call as "authorization: Bearer <token>". Errors: grpc.RpcError (its
code() and details() say what failed: UNAUTHENTICATED for a bad token, UNAVAILABLE without a
server, INVALID_ARGUMENT naming the field).
"""

import importlib
import pkgutil

import grpc
from google.protobuf import json_format

import visa.v1 as _v1
from visa import _core

__all__ = ["Client", "instance_key", "to_dict"]

BATCH_GET_MAX_KEYS = 1024  # the server's limit per BatchGetAudits call


def to_dict(message):
    """A message as a dict with the proto field names (enums by name; absent optional fields
    stay absent; int64 values are strings, as in protobuf's JSON mapping)."""
    return json_format.MessageToDict(message, preserving_proto_field_name=True)


def instance_key(audit_key):
    """The instance's key of an audit key: the key without its view suffix "#v<k>" (k in 1..7;
    "X#v2" -> "X"), any other key as it is. The C++ function itself (core/view_key.h)."""
    return _core.instance_key(audit_key)


def _generated_modules():
    for info in pkgutil.iter_modules(_v1.__path__):
        if info.name.endswith("_pb2_grpc"):
            yield importlib.import_module(f"visa.v1.{info.name}")


class Client:
    """One channel to a server; `stub(service)` gives the generated stub of any visa.v1 service."""

    def __init__(self, address, timeout=10.0, credentials=None, token=None):
        self.address = address
        self.timeout = timeout
        self.metadata = (("authorization", f"Bearer {token}"),) if token else ()
        if credentials is None:
            self._channel = grpc.insecure_channel(address)
        else:
            self._channel = grpc.secure_channel(address, credentials)
        self._stubs = {}

    def stub(self, service):
        """The stub of visa.v1.<service> (e.g. "Meta")."""
        if service not in self._stubs:
            for module in _generated_modules():
                cls = getattr(module, f"{service}Stub", None)
                if cls is not None:
                    self._stubs[service] = cls(self._channel)
                    break
            else:
                raise ValueError(f"service {service!r}: not in proto/visa/v1")
        return self._stubs[service]

    def version(self):
        """The server's VersionInfo (visa.v1.MetaService/GetVersion) as a dict: the project version, the
        git revision it was built from and its library versions (what `visa version` prints)."""
        from visa.v1 import version_pb2

        reply = self.stub("MetaService").GetVersion(version_pb2.GetVersionRequest(),
                                                    timeout=self.timeout, metadata=self.metadata)
        return to_dict(reply.version_info)

    def get_audit(self, key):
        """The AuditRecord message of `key`, or None when the bank has no audit for it."""
        from visa.v1 import audit_service_pb2 as pb

        try:
            return self.stub("AuditService").GetAudit(pb.GetAuditRequest(audit_key=key),
                                                      timeout=self.timeout,
                                                      metadata=self.metadata).record
        except grpc.RpcError as e:
            if e.code() == grpc.StatusCode.NOT_FOUND:
                return None
            raise

    def batch_get_audits(self, keys, view="full"):
        """(records, missing): the AuditRecord messages of the keys that have one and the keys
        that have none, both in request order; in calls of at most 1024 keys. view="training"
        asks for the fields trainers read only (visa.v1.AuditView, about a sixth of the
        bytes)."""
        from visa.v1 import audit_service_pb2 as pb

        views = {"full": pb.AUDIT_VIEW_FULL, "training": pb.AUDIT_VIEW_TRAINING}
        if view not in views:
            raise ValueError(f"view: {view!r} is not 'full' or 'training'")
        keys = list(keys)
        found, missing = [], []
        for i in range(0, len(keys), BATCH_GET_MAX_KEYS):
            reply = self.stub("AuditService").BatchGetAudits(
                pb.BatchGetAuditsRequest(audit_keys=keys[i:i + BATCH_GET_MAX_KEYS],
                                         view=views[view]),
                timeout=self.timeout, metadata=self.metadata)
            found.extend(reply.records)
            missing.extend(reply.missing_keys)
        return found, missing

    def get_audits(self, keys, view="full"):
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

    def stats(self):
        """The server's GetStatsResponse message: queue counts and the paper's diagnostic
        tables."""
        from visa.v1 import audit_service_pb2 as pb

        return self.stub("AuditService").GetStats(pb.GetStatsRequest(), timeout=self.timeout,
                                                  metadata=self.metadata)

    def progress(self):
        """The server's Progress message (pending, leased, done, failed, rate, ETA)."""
        from visa.v1 import audit_service_pb2 as pb

        return self.stub("AuditService").GetProgress(pb.GetProgressRequest(),
                                                     timeout=self.timeout,
                                                     metadata=self.metadata).progress

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
