"""The Python gRPC client generated from proto/visa/v1 at build time: real gRPC over loopback
against a server made from the same generated modules (the token in every call, batches split
at the server's 1024-key limit, NOT_FOUND as None, records matched to instance keys when the
server answers with a chosen view), and a clear error (visa.Unavailable) without a server. The client against a
real `visa serve` is in test_from_server.py."""

import contextlib
from concurrent import futures

import grpc
import pytest

import visa

from visa.client import Client, instance_key, to_dict
from visa.v1 import audit_service_pb2, audit_service_pb2_grpc, version_pb2, version_pb2_grpc


@contextlib.contextmanager
def _serving(add_servicer, servicer, workers=1):
    """A real gRPC server on a loopback port with `servicer`; yields its address."""
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=workers))
    add_servicer(servicer, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        yield f"127.0.0.1:{port}"
    finally:
        server.stop(None)


class _Meta(version_pb2_grpc.MetaServiceServicer):
    def GetVersion(self, request, context):
        return version_pb2.GetVersionResponse(
            version_info=version_pb2.VersionInfo(version="9.8.7", git_revision="abc123"))


def test_version_over_loopback():
    with _serving(version_pb2_grpc.add_MetaServiceServicer_to_server, _Meta()) as address:
        with Client(address) as c:
            assert c.version() == {"version": "9.8.7", "git_revision": "abc123"}


def test_no_server_is_unavailable_and_unknown_service_is_named():
    with Client("127.0.0.1:1", timeout=2) as c:
        with pytest.raises(visa.Unavailable) as e:
            c.version()
        assert e.value.code == "UNAVAILABLE"
        with pytest.raises(ValueError, match="'Nope'"):
            c.stub("Nope")


class _Audits(audit_service_pb2_grpc.AuditServiceServicer):
    """Answers for keys starting with "k"; remembers each call's keys and authorization."""

    def __init__(self):
        self.calls = []

    def _auth(self, context):
        return dict(context.invocation_metadata()).get("authorization")

    def GetAudit(self, request, context):
        self.calls.append(([request.audit_key], self._auth(context)))
        if not request.audit_key.startswith("k"):
            context.abort(grpc.StatusCode.NOT_FOUND, f"no audit for {request.audit_key}")
        return audit_service_pb2.GetAuditResponse(record=audit_service_pb2.AuditRecord(
            crop=audit_service_pb2.CropRecord(audit_key=request.audit_key),
            raw_response="r-" + request.audit_key))

    def BatchGetAudits(self, request, context):
        self.calls.append((list(request.audit_keys), self._auth(context)))
        reply = audit_service_pb2.BatchGetAuditsResponse()
        for k in request.audit_keys:
            if k.startswith("k"):
                reply.records.add(crop=audit_service_pb2.CropRecord(audit_key=k))
            else:
                reply.missing_keys.append(k)
        return reply

    def GetStats(self, request, context):
        self.calls.append(([], self._auth(context)))
        return audit_service_pb2.GetStatsResponse(done=7, audited_instances=7)


def test_audit_rpcs_carry_the_token_and_batch_in_server_sized_calls():
    servicer = _Audits()
    with _serving(audit_service_pb2_grpc.add_AuditServiceServicer_to_server, servicer,
                  workers=2) as address:
        with Client(address, token="tok-1") as c:
            assert c.get_audit("k1").raw_response == "r-k1"
            assert c.get_audit("x1") is None
            keys = [f"k{i}" if i % 3 else f"x{i}" for i in range(2500)]
            found, missing = c.batch_get_audits(keys)
            assert [r.crop.audit_key for r in found] == [k for k in keys if k[0] == "k"]
            assert missing == [k for k in keys if k[0] == "x"]
            assert to_dict(c.stats()) == {"done": "7", "audited_instances": "7"}
        sizes = [len(k) for k, _ in servicer.calls[2:5]]
        assert sizes == [1024, 1024, 452]
        assert {auth for _, auth in servicer.calls} == {"Bearer tok-1"}


def test_instance_key_strips_only_a_view_suffix():
    assert instance_key("e93e98b6#v2") == "e93e98b6"
    assert instance_key("e93e98b6#v7") == "e93e98b6"
    assert instance_key("e93e98b6") == "e93e98b6"
    for not_a_view in ["e93e98b6#v0", "e93e98b6#v8", "e93e98b6#v12", "#v1", "a#x1", ""]:
        assert instance_key(not_a_view) == not_a_view


class _ChosenViews(audit_service_pb2_grpc.AuditServiceServicer):
    """A bank whose instances "i<n>" were re-audited: an instance key gives its chosen audit,
    view 1 for odd n ("i<n>#v1"); a view key gives that view; keys starting with "x" have none."""

    def BatchGetAudits(self, request, context):
        reply = audit_service_pb2.BatchGetAuditsResponse()
        for k in request.audit_keys:
            if k.startswith("x"):
                reply.missing_keys.append(k)
                continue
            chosen = k if "#" in k or int(k[1:]) % 2 == 0 else k + "#v1"
            reply.records.add(crop=audit_service_pb2.CropRecord(audit_key=chosen))
        return reply


def test_get_audits_matches_chosen_views_to_the_instance_keys_asked_for():
    with _serving(audit_service_pb2_grpc.add_AuditServiceServicer_to_server,
                  _ChosenViews()) as address:
        with Client(address) as c:
            keys = ["i0", "i1", "x1", "i2#v1", "i3", "i3", "x2"] + [f"i{n}" for n in range(4, 1500)]
            got = c.get_audits(keys)
            assert set(got) == set(keys)
            assert got["i0"].crop.audit_key == "i0"
            assert got["i1"].crop.audit_key == "i1#v1"  # the chosen view of instance i1
            assert got["i3"].crop.audit_key == "i3#v1"
            assert got["i2#v1"].crop.audit_key == "i2#v1"  # a view asked for by its own key
            assert got["x1"] is None and got["x2"] is None
            for n in range(4, 1500):  # past one call's 1024 keys
                assert instance_key(got[f"i{n}"].crop.audit_key) == f"i{n}"
