"""visa.client.Client against a real `visa serve` (a bank that `visa audit` filled from the
simulator) and against real gRPC servers of its own over loopback (TLS and mutual TLS with
openssl-made certificates, a reply larger than gRPC's default 4 MiB, the deadline a call
carries): the client works with grpcio and the generated modules only (visa._core made
unimportable), its instance_key equals the C++ one, and Client and AuditSource raise the same
visa.Error classes with the server's message and the next step."""

import contextlib
import os
import random
import re
import subprocess
import sys
import textwrap
from concurrent import futures

import grpc
import pytest

import serving
import visa
from serving import ADMIN, READER
from visa import _core
from visa.client import MAX_MESSAGE_BYTES, Client, instance_key
from visa.v1 import audit_service_pb2 as pb
from visa.v1 import audit_service_pb2_grpc as pb_grpc


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with serving.served_bank(tmp_path_factory.mktemp("client")) as s:
        yield s


def test_the_client_works_without_the_extension(served):
    """A fresh interpreter in which `import visa._core` fails: visa.client reads the served
    audits; the names that need the extension say so."""
    script = textwrap.dedent(f"""
        import sys
        sys.modules["visa._core"] = None   # any import of it raises ImportError
        import visa, visa.client
        assert "torch" not in sys.modules, "import visa imports torch"
        with visa.client.Client({served['address']!r}, token_file={served['reader_tokens']!r}) as c:
            keys = {served['keys']!r}
            found, missing = c.batch_get_audits(keys + ["nope"])
            print(len(found), missing)
            print(len(list(c.list_audits(page_size=5))))
            print(c.get_audit(keys[0]).crop.audit_key == keys[0])
            print(visa.client.instance_key(keys[0] + "#v3") == keys[0])
        try:
            visa.AuditSource
        except ImportError as e:
            print("ImportError:", e)
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0] == f"{len(served['keys'])} ['nope']"
    assert lines[1] == str(len(served["keys"]))
    assert lines[2:4] == ["True", "True"]
    assert lines[4].startswith("ImportError: visa.AuditSource needs the C++ extension")
    assert "pip install ./python" in lines[4] and "visa.client" in lines[4]


def test_instance_key_equals_the_cpp_one_on_many_keys():
    rng = random.Random(7)
    alphabet = "ab#v0123456789xé_-"
    keys = ["", "#", "#v", "#v1", "a#v1", "a#v0", "a#v7", "a#v8", "a#v9", "a#v12", "ab#v3",
            "a#V1", "a#v1 ", "é#v2", "x#v1#v2", "#v1#v1", "e93e98b6#v2", "e93e98b6"]
    keys += ["".join(rng.choice(alphabet) for _ in range(rng.randint(0, 9))) for _ in range(20000)]
    keys += [f"{rng.getrandbits(64):016x}#v{k}" for k in range(10) for _ in range(50)]
    views = 0
    for k in keys:
        assert instance_key(k) == _core.instance_key(k), k
        views += instance_key(k) != k
    assert views > 300, "the sample holds view keys"


def test_token_sources_pages_progress_and_errors(served, monkeypatch, tmp_path):
    addr, keys = served["address"], served["keys"]
    monkeypatch.delenv("VISA_TOKEN", raising=False)
    with Client(addr, token_file=served["reader_tokens"]) as c:
        assert "token from token_file" in repr(c) and "plaintext" in repr(c)
        # Every page of ListAudits, in key order; the page token of the last page is "".
        listed = [r.crop.audit_key for r in c.list_audits(page_size=5)]
        assert listed == sorted(keys)
        assert c.next_page_token == ""
        first = list(c.list_audits(page_size=5, limit=5))
        assert [r.crop.audit_key for r in first] == sorted(keys)[:5]
        rest = [r.crop.audit_key for r in c.list_audits(page_size=5, page_token=c.next_page_token)]
        assert rest == sorted(keys)[5:]
        cars = sorted(k["audit_key"] for k in served["crops"] if k["annotation_class"] == "car")
        assert cars, "the painted crops include cars"
        assert [r.crop.audit_key for r in c.list_audits(annotation_class="car")] == cars
        with pytest.raises(visa.InvalidArgument, match="annotation_class: 'plane' is not one of"):
            list(c.list_audits(annotation_class="plane"))
        # WatchProgress: updates until the caller stops.
        updates = []
        for p in c.watch_progress(interval=0.1):
            updates.append(p)
            if len(updates) == 2:
                break
        assert [u.done for u in updates] == [len(keys)] * 2
        # A reader may not pause the workers: PERMISSION_DENIED, a PermissionError.
        with pytest.raises(visa.PermissionDenied) as e:
            c.call("AuditService", "Pause", pb.PauseRequest())
        assert isinstance(e.value, PermissionError) and e.value.code == "PERMISSION_DENIED"
    with Client(addr, token=ADMIN) as c:  # an admin may, but this server runs no workers
        with pytest.raises(visa.FailedPrecondition) as e:
            c.call("AuditService", "Resume", pb.ResumeRequest())
        assert isinstance(e.value, ValueError)
        assert e.value.server_message == "Resume: this server runs no workers"
    monkeypatch.setenv("VISA_TOKEN", READER)
    with Client(addr) as c:
        assert "token from $VISA_TOKEN" in repr(c)
        assert c.get_audit(keys[0]).crop.audit_key == keys[0]
        assert c.get_audit("no-such-key") is None
    monkeypatch.setenv("VISA_TOKEN", "")
    with pytest.raises(visa.InvalidArgument, match=r"\$VISA_TOKEN: empty"):
        Client(addr)
    monkeypatch.delenv("VISA_TOKEN")
    empty = tmp_path / "empty.token"
    empty.write_text("# nothing\n\n")
    with pytest.raises(visa.InvalidArgument, match="token_file: .*empty.token holds no token"):
        Client(addr, token_file=empty)
    with pytest.raises(ValueError, match="expected host:port, got 'localhost'"):
        Client("localhost")


def test_the_address_defaults_to_visa_server(served, monkeypatch):
    """$VISA_SERVER is the address when none is given, as for the `visa` commands; an address
    given wins; with neither, the error says what to pass."""
    monkeypatch.setenv("VISA_SERVER", served["address"])
    monkeypatch.setenv("VISA_TOKEN", READER)
    with Client() as c:
        assert c.address == served["address"]
        assert c.get_audit(served["keys"][0]).crop.audit_key == served["keys"][0]
    with Client("127.0.0.1:1") as c:
        assert c.address == "127.0.0.1:1"
    source = visa.AuditSource.from_server()
    assert source.origin == served["address"]
    assert source.fetch(served["keys"]) == []
    monkeypatch.delenv("VISA_SERVER")
    with pytest.raises(visa.InvalidArgument, match=r"host:port .* or set \$VISA_SERVER"):
        Client()
    with pytest.raises(ValueError, match=r"or set \$VISA_SERVER"):
        visa.AuditSource.from_server()


def test_client_and_audit_source_raise_the_same_errors(served, monkeypatch):
    addr = served["address"]
    monkeypatch.delenv("VISA_TOKEN", raising=False)
    with Client(addr, token="not-a-token") as c:
        with pytest.raises(visa.Unauthenticated) as from_client:
            c.batch_get_audits(served["keys"])
    with pytest.raises(visa.Unauthenticated) as from_source:
        visa.AuditSource.from_server(addr, token="not-a-token")
    for e in (from_client.value, from_source.value):
        assert isinstance(e, visa.Error) and isinstance(e, PermissionError)
        assert e.code == "UNAUTHENTICATED" and e.address == addr
        assert e.server_message == "unknown token"
        assert "is not in the server's tokens files" in e.next_step
        assert str(e).startswith(f"audit server {addr}: UNAUTHENTICATED: unknown token; ")
    with Client("127.0.0.1:1", timeout=3) as c:
        with pytest.raises(visa.Unavailable) as from_client:
            c.version()
    with pytest.raises(visa.Unavailable) as from_source:
        visa.AuditSource.from_server("127.0.0.1:1", token=READER, timeout=3)
    for e in (from_client.value, from_source.value):
        assert isinstance(e, ConnectionError) and e.code == "UNAVAILABLE"
        assert e.next_step == "nothing answers at 127.0.0.1:1; is `visa serve` running there?"
        assert e.server_message
    with pytest.raises(visa.InvalidArgument):
        visa.AuditSource.from_server("localhost", token=READER)


@contextlib.contextmanager
def _python_server(servicer, credentials=None):
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=2),
                         options=[("grpc.max_send_message_length", 64 << 20)])
    pb_grpc.add_AuditServiceServicer_to_server(servicer, server)
    if credentials is None:
        port = server.add_insecure_port("127.0.0.1:0")
    else:
        port = server.add_secure_port("127.0.0.1:0", credentials)
    server.start()
    try:
        yield port
    finally:
        server.stop(None)


class _Big(pb_grpc.AuditServiceServicer):
    """BatchGetAudits answers each key with a record of `size` bytes of raw answer; GetStats
    reports the deadline the call carries (seconds left, in `done`)."""

    def __init__(self, size):
        self.size = size

    def BatchGetAudits(self, request, context):
        reply = pb.BatchGetAuditsResponse()
        for k in request.audit_keys:
            reply.records.add(crop=pb.CropRecord(audit_key=k), raw_response="x" * self.size)
        return reply

    def GetStats(self, request, context):
        return pb.GetStatsResponse(done=int(context.time_remaining()))


def test_receive_limit_is_the_servers_and_calls_carry_the_deadline():
    limits = open(os.path.join(os.environ["VISA_SOURCE_DIR"], "audit", "limits.h")).read()
    assert re.search(r"max_message_bytes = 16 << 20;", limits)
    assert MAX_MESSAGE_BYTES == 16 << 20
    with _python_server(_Big(6 << 20)) as port:
        with Client(f"127.0.0.1:{port}", timeout=45) as c:
            found, _ = c.batch_get_audits(["k"])  # 6 MiB: over gRPC's default 4 MiB
            assert len(found[0].raw_response) == 6 << 20
            assert 30 < c.stats().done <= 45
        with Client(f"127.0.0.1:{port}", max_message_bytes=4 << 20) as c:
            with pytest.raises(visa.Error) as e:
                c.batch_get_audits(["k"])
            assert e.value.code == "RESOURCE_EXHAUSTED"
            assert "raise max_message_bytes" in e.value.next_step


def _openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def _certificates(d):
    """A CA, a server certificate for localhost and a client certificate, both signed by it."""
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=test-ca",
             "-keyout", "ca.key", "-out", "ca.pem", cwd=d)
    (d / "san.ext").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    for name in ("server", "client"):
        _openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN={name}", "-keyout",
                 f"{name}.key", "-out", f"{name}.csr", cwd=d)
        _openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
                 "-CAcreateserial", "-days", "2", "-extfile", "san.ext", "-out", f"{name}.pem",
                 cwd=d)
    return {n: str(d / n) for n in ("ca.pem", "server.pem", "server.key", "client.pem",
                                     "client.key")}


def test_tls_and_mutual_tls(tmp_path):
    c = _certificates(tmp_path)
    read = lambda p: open(p, "rb").read()  # noqa: E731
    creds = grpc.ssl_server_credentials([(read(c["server.key"]), read(c["server.pem"]))],
                                        root_certificates=read(c["ca.pem"]),
                                        require_client_auth=True)
    with _python_server(_Big(10), creds) as port:
        address = f"localhost:{port}"
        with Client(address, tls_ca=c["ca.pem"], tls_cert=c["client.pem"],
                    tls_key=c["client.key"]) as client:
            assert "TLS" in repr(client)
            found, _ = client.batch_get_audits(["k1", "k2"])
            assert [r.crop.audit_key for r in found] == ["k1", "k2"]
        with Client(address, tls_ca=c["ca.pem"], timeout=5) as client:  # no client certificate
            with pytest.raises(visa.Unavailable):
                client.batch_get_audits(["k1"])
        with Client(address, timeout=5) as client:  # plaintext to a TLS port
            with pytest.raises(visa.Unavailable):
                client.batch_get_audits(["k1"])
    with pytest.raises(visa.InvalidArgument, match="tls_cert and tls_key: give both"):
        Client("localhost:1", tls_ca=c["ca.pem"], tls_cert=c["client.pem"])
    with pytest.raises(visa.InvalidArgument, match="tls_ca: cannot read"):
        Client("localhost:1", tls_ca=str(tmp_path / "missing.pem"))
