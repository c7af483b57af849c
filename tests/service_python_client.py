#!/usr/bin/python3
"""An independent client of the audit service, in Python with Debian's python3-grpcio only.

It knows nothing of the service's .proto files: it asks the server by reflection
(grpc.reflection.v1alpha, whose few messages are built here from descriptor_pb2, since Debian
ships no grpcio-reflection package), builds the message classes from the file descriptors the
server sends, calls the standard health check and fetches one audit.

  /usr/bin/python3 service_python_client.py ADDRESS TOKEN AUDIT_KEY

Prints one JSON object: the services listed, the health status, the audit fetched, and the
status code of a call without a token. Exits 0 when every step worked.
"""
import json
import sys

import grpc
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def reflection_classes():
    f = descriptor_pb2.FileDescriptorProto()
    f.name = "visa_py_reflection_subset.proto"
    f.package = "grpc.reflection.v1alpha"
    f.syntax = "proto3"
    T = descriptor_pb2.FieldDescriptorProto

    def msg(name, fields):
        m = f.message_type.add()
        m.name = name
        for fname, number, ftype, label, type_name in fields:
            fd = m.field.add()
            fd.name, fd.number, fd.type, fd.label = fname, number, ftype, label
            if type_name:
                fd.type_name = ".grpc.reflection.v1alpha." + type_name

    opt, rep = T.LABEL_OPTIONAL, T.LABEL_REPEATED
    msg("ServerReflectionRequest", [
        ("host", 1, T.TYPE_STRING, opt, None),
        ("file_containing_symbol", 4, T.TYPE_STRING, opt, None),
        ("list_services", 7, T.TYPE_STRING, opt, None),
    ])
    msg("FileDescriptorResponse", [("file_descriptor_proto", 1, T.TYPE_BYTES, rep, None)])
    msg("ServiceResponse", [("name", 1, T.TYPE_STRING, opt, None)])
    msg("ListServiceResponse", [("service", 1, T.TYPE_MESSAGE, rep, "ServiceResponse")])
    msg("ErrorResponse", [("error_code", 1, T.TYPE_INT32, opt, None),
                          ("error_message", 2, T.TYPE_STRING, opt, None)])
    msg("ServerReflectionResponse", [
        ("valid_host", 1, T.TYPE_STRING, opt, None),
        ("file_descriptor_response", 4, T.TYPE_MESSAGE, opt, "FileDescriptorResponse"),
        ("list_services_response", 6, T.TYPE_MESSAGE, opt, "ListServiceResponse"),
        ("error_response", 7, T.TYPE_MESSAGE, opt, "ErrorResponse"),
    ])
    pool = descriptor_pool.DescriptorPool()
    pool.Add(f)
    return (message_class(pool, "grpc.reflection.v1alpha.ServerReflectionRequest"),
            message_class(pool, "grpc.reflection.v1alpha.ServerReflectionResponse"))


def message_class(pool, full_name):
    d = pool.FindMessageTypeByName(full_name)
    if hasattr(message_factory, "GetMessageClass"):
        return message_factory.GetMessageClass(d)
    return message_factory.MessageFactory(pool).GetPrototype(d)


def reflect(channel, requests):
    Req, Resp = reflection_classes()
    call = channel.stream_stream(
        "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
        request_serializer=lambda m: m.SerializeToString(),
        response_deserializer=Resp.FromString)
    reqs = []
    for field, value in requests:
        r = Req()
        setattr(r, field, value)
        reqs.append(r)
    return list(call(iter(reqs), timeout=10))


def pool_for(channel, symbols):
    """A descriptor pool holding the files that define `symbols`, as the server describes them."""
    files = {}
    for resp in reflect(channel, [("file_containing_symbol", s) for s in symbols]):
        if resp.HasField("error_response"):
            raise RuntimeError("reflection: " + resp.error_response.error_message)
        for raw in resp.file_descriptor_response.file_descriptor_proto:
            fd = descriptor_pb2.FileDescriptorProto.FromString(raw)
            files[fd.name] = fd
    pool = descriptor_pool.DescriptorPool()
    added = set()
    while len(added) < len(files):
        progress = False
        for name, fd in files.items():
            if name not in added and all(d in added for d in fd.dependency):
                pool.Add(fd)
                added.add(name)
                progress = True
        if not progress:
            raise RuntimeError("reflection: unresolved dependencies in " + str(sorted(files)))
    return pool


def unary(channel, method, Req, Resp, request, token):
    call = channel.unary_unary(method, request_serializer=lambda m: m.SerializeToString(),
                               response_deserializer=Resp.FromString)
    md = [("authorization", "Bearer " + token)] if token else []
    return call(request, metadata=md, timeout=10)


def main():
    address, token, key = sys.argv[1], sys.argv[2], sys.argv[3]
    out = {}
    with grpc.insecure_channel(address) as channel:
        listed = reflect(channel, [("list_services", "*")])
        out["services"] = sorted(s.name for s in listed[0].list_services_response.service)

        pool = pool_for(channel, ["grpc.health.v1.Health", "visa.v1.AuditService"])
        HReq = message_class(pool, "grpc.health.v1.HealthCheckRequest")
        HResp = message_class(pool, "grpc.health.v1.HealthCheckResponse")
        h = unary(channel, "/grpc.health.v1.Health/Check", HReq, HResp, HReq(), token)
        out["health"] = HResp.DESCRIPTOR.fields_by_name["status"].enum_type \
            .values_by_number[h.status].name

        GReq = message_class(pool, "visa.v1.GetAuditRequest")
        Resp = message_class(pool, "visa.v1.GetAuditResponse")
        rec = unary(channel, "/visa.v1.AuditService/GetAudit", GReq, Resp,
                    GReq(audit_key=key), token).record
        cls = rec.DESCRIPTOR.fields_by_name["audit"].message_type \
            .fields_by_name["object_class"].enum_type
        out["audit"] = {
            "audit_key": rec.crop.audit_key,
            "scene_token": rec.crop.scene_token,
            "object_class": cls.values_by_number[rec.audit.object_class].name
            if rec.audit.HasField("object_class") else None,
            "confidence": rec.audit.confidence if rec.audit.HasField("confidence") else None,
            "status": rec.DESCRIPTOR.fields_by_name["status"].enum_type
            .values_by_number[rec.status].name,
        }
        try:
            unary(channel, "/visa.v1.AuditService/GetAudit", GReq, Resp, GReq(audit_key=key), "")
            out["no_token"] = "OK"
        except grpc.RpcError as e:
            out["no_token"] = e.code().name
    print(json.dumps(out, sort_keys=True))


if __name__ == "__main__":
    main()
