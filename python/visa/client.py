"""A plain gRPC client of the audit server, over the modules that protoc (with grpc_python_plugin)
generates from proto/visa/v1/*.proto at build time (importable as visa.v1.<name>_pb2 / _pb2_grpc).

    from visa.client import Client
    with Client("localhost:50051") as c:
        print(c.version())           # {"version": "0.1.0", "git_revision": ..., ...}
    # Any RPC of the generated stubs: c.stub("Meta").GetVersion(visa.v1.version_pb2...)

Errors: grpc.RpcError from the stubs (its code() and details() say what failed).
"""

import importlib
import pkgutil

import grpc
from google.protobuf import json_format

import visa.v1 as _v1

__all__ = ["Client"]


def _generated_modules():
    for info in pkgutil.iter_modules(_v1.__path__):
        if info.name.endswith("_pb2_grpc"):
            yield importlib.import_module(f"visa.v1.{info.name}")


class Client:
    """One channel to a server; `stub(service)` gives the generated stub of any visa.v1 service."""

    def __init__(self, address, timeout=10.0, credentials=None):
        self.address = address
        self.timeout = timeout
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
        """The server's VersionInfo as a dict."""
        from visa.v1 import version_pb2

        reply = self.stub("Meta").GetVersion(version_pb2.GetVersionRequest(), timeout=self.timeout)
        return json_format.MessageToDict(reply, preserving_proto_field_name=True)

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
