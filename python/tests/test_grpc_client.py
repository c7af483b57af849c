"""The Python gRPC client generated from proto/visa/v1 at build time: real gRPC over loopback
against a server made from the same generated modules, and a clear error without a server."""

from concurrent import futures

import grpc
import pytest

from visa.client import Client
from visa.v1 import version_pb2, version_pb2_grpc


class _Meta(version_pb2_grpc.MetaServicer):
    def GetVersion(self, request, context):
        return version_pb2.VersionInfo(version="9.8.7", git_revision="abc123")


def test_version_over_loopback():
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=1))
    version_pb2_grpc.add_MetaServicer_to_server(_Meta(), server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        with Client(f"127.0.0.1:{port}") as c:
            assert c.version() == {"version": "9.8.7", "git_revision": "abc123"}
    finally:
        server.stop(None)


def test_no_server_is_unavailable_and_unknown_service_is_named():
    with Client("127.0.0.1:1", timeout=2) as c:
        with pytest.raises(grpc.RpcError) as e:
            c.version()
        assert e.value.code() == grpc.StatusCode.UNAVAILABLE
        with pytest.raises(ValueError, match="'Nope'"):
            c.stub("Nope")
