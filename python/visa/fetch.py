"""Where the audits come from: a running audit server (`visa serve`; BatchGetAudits over gRPC),
an export (JSONL of audit records, `visa export`), a bank directory (read-only), or records in
memory. Each batch's keys are fetched in one call and cached.

    audits = visa.AuditSource.from_server("audit-host:50051", token_file="reader.token")
    audits = visa.AuditSource.from_bank("bank/")
    missing = audits.fetch(frame.audit_keys())  # the keys without an audit
    audits.prefetch(next_frame.audit_keys())    # background load of the next batch's keys
    audits.get("6dd2cbf4...")                   # the record as a dict, or None

This is the C++ trainer's AuditFetcher (LRU cache with negative caching, batched loads,
background prefetch; fetch/audit_fetcher.h) over its sources; from a server, the C++ gRPC
source of the trainer (fetch/grpc_audit_source.h). VisaLoss fetches every batch's keys in one
call.

Audits that arrive while a source is read (training while generation runs): a bank or a server
source keeps a key without an audit, or with an invalid or failed one, for `miss_lifetime`
seconds (default 30), then asks for it again; refresh() asks again at the next fetch. Valid and
repaired records are kept until evicted or refresh(records=True) (see refresh()).

Errors from a server are those of visa.client.Client (visa/errors.py): visa.Unauthenticated or
visa.PermissionDenied for a bad token (both PermissionErrors), visa.Unavailable when it cannot be
reached or is draining (UNAVAILABLE, DEADLINE_EXCEEDED; a ConnectionError), each with the
server's address, the gRPC code's name, the server's message and what to do next
(e.server_message, e.next_step).
"""

import errno
import json
import math
import os
from typing import Iterable, List, Optional, Union

from visa import _core, errors


# What the training view holds (proto_convert/audit_view.h): these crop fields, the canonical
# audit without its reason, and the status.
_TRAINING_CROP_FIELDS = ("audit_key", "instance_token", "scene_token", "sample_token",
                         "frame_index", "box_index", "annotation_class")


def _training_fields(record: dict) -> dict:
    crop = record.get("crop", {})
    audit = {k: v for k, v in record.get("audit", {}).items() if k != "reason"}
    return {"crop": {k: crop[k] for k in _TRAINING_CROP_FIELDS if k in crop}, "audit": audit,
            "status": record.get("status")}


DEFAULT_MISS_LIFETIME = 30.0  # seconds; the C++ fetcher's kDefaultMissLifetime


def _lifetime(seconds) -> float:
    """`miss_lifetime` as float seconds; None is for ever."""
    return math.inf if seconds is None else float(seconds)


def _must_exist(path, what):
    if not os.path.exists(str(path)):
        raise FileNotFoundError(errno.ENOENT, f"no such {what}", str(path))


class AuditSource:
    """A read-only set of audit records keyed by audit key. Not thread-safe."""

    def __init__(self, impl):
        self._impl = impl
        self._prior = {}

    @classmethod
    def from_jsonl(cls, path: Union[str, os.PathLike]) -> "AuditSource":
        """An export file (`visa export`), indexed at open. FileNotFoundError when there is no
        such file; ValueError names the line of a bad record, or says what the path is instead
        (a bank directory: use from_bank; a crop manifest: audit it first)."""
        _must_exist(path, "audit export (a JSONL file from `visa export`)")
        return cls(_core.AuditSource.from_jsonl(str(path)))

    @classmethod
    def from_bank(cls, directory: Union[str, os.PathLike],
                  miss_lifetime: Optional[float] = DEFAULT_MISS_LIFETIME) -> "AuditSource":
        """A bank directory opened read-only. FileNotFoundError when there is no such
        directory; ValueError when the path is not a bank (an export file: use from_jsonl).

        Another process (`visa audit`, `visa serve`) may write the bank while it is read: each
        fetch reads what is committed then. A key found without an audit (or with an invalid or
        failed one) is asked for again after `miss_lifetime` seconds (default 30; 0: at every
        fetch; None or math.inf: never); refresh() asks again at once. ValueError for a negative
        lifetime."""
        _must_exist(directory, "audit bank directory")
        return cls(_core.AuditSource.from_bank(str(directory),
                                               miss_lifetime_s=_lifetime(miss_lifetime)))

    @classmethod
    def from_server(cls, address: Optional[str] = None, token: Optional[str] = None,
                    token_file: Optional[Union[str, os.PathLike]] = None, timeout: float = 30.0,
                    tls_ca: Optional[str] = None, tls_cert: Optional[str] = None,
                    tls_key: Optional[str] = None, tls_server_name: Optional[str] = None,
                    check: bool = True, view: str = "full",
                    retry_timeout: float = 120.0,
                    miss_lifetime: Optional[float] = DEFAULT_MISS_LIFETIME) -> "AuditSource":
        """A running audit server at host:port (`address`, else $VISA_SERVER), read with a
        reader token: `token`, else the first non-comment line of `token_file`, else
        $VISA_TOKEN. TLS when `tls_ca` (PEM file) is given, mutual TLS with `tls_cert` and
        `tls_key`. `timeout` (seconds) per RPC.

        With check=True (default) the health and the token are checked here, so that a bad token
        (visa.Unauthenticated) or an unreachable server (visa.Unavailable) fails at once rather
        than at the first batch. visa.InvalidArgument (a ValueError) for a malformed address or
        an empty token file. Open it in the process that trains, after any fork.

        view="training" asks the server for the fields grounding and the losses read (the audit
        without its reason, the status, the crop's keys and tokens): about a sixth of the bytes
        of view="full", for training loops; get() then returns those fields only. ValueError
        for another view.

        A restart of the server does not end training: a fetch that finds it unreachable
        (UNAVAILABLE, DEADLINE_EXCEEDED) retries with backoff (0.1 s doubling to 2 s) for up to
        `retry_timeout` seconds (default 120; 0: no retry), writing one line to stderr when the
        outage begins and one when it ends; visa.Unavailable once that time has passed. The
        check at open is not retried, so a wrong address still fails at once.

        The server may be auditing while it is read: a key found without an audit (or with an
        invalid or failed one) is asked for again after `miss_lifetime` seconds (default 30;
        0: at every fetch; None or math.inf: never); refresh() asks again at once. ValueError
        for a negative lifetime."""
        return cls(_core.AuditSource.from_server(
            errors.server_address(address), token=token or "", token_file=str(token_file or ""),
            timeout_s=float(timeout), tls_ca=str(tls_ca or ""), tls_cert=str(tls_cert or ""),
            tls_key=str(tls_key or ""), tls_server_name=tls_server_name or "", check=bool(check),
            view=str(view), retry_timeout_s=float(retry_timeout),
            miss_lifetime_s=_lifetime(miss_lifetime)))

    @classmethod
    def from_records(cls, records: Iterable[Union[dict, str]]) -> "AuditSource":
        """Records given as dicts (the export's JSON form) or JSON strings."""
        lines = [r if isinstance(r, str) else json.dumps(r) for r in records]
        return cls(_core.AuditSource.from_json_records(lines))

    def fetch(self, keys: Iterable[str]) -> List[str]:
        """Makes these keys' records the current ones (cache first; one batch for the rest).
        Returns the keys that have no audit, in the order given."""
        return self._impl.fetch(list(keys))

    def prefetch(self, keys: Iterable[str]) -> None:
        """Loads these keys into the cache in the background (e.g. the next batch's frames)."""
        self._impl.prefetch_async(list(keys))

    def wait_for_prefetches(self) -> None:
        self._impl.wait_for_prefetches()

    def refresh(self, records: bool = False) -> None:
        """Forgets the cached misses, so the next fetch asks the source again for every key it
        found without an audit or with an invalid or failed one (the bank can still give those
        another: the re-audit policy audits an instance's next view, retry-failed a failed crop
        again), whatever their `miss_lifetime`.

        Valid and repaired records stay cached: the bank changes one only when the re-audit
        policy with a reliability floor audits a further view because it is below the floor
        (and that view is more reliable), when a higher floor is set, when an admin replaces
        the crop, or when an import or merge writes the key. records=True forgets every cached
        record too, for those cases. An export or records in memory never change: there a
        refresh only costs the next fetch a reload."""
        self._impl.refresh(bool(records))

    def get(self, key: str) -> Optional[dict]:
        """The record under `key` as a dict, or None. From a server in the training view, only
        the fields that view holds: crop (its keys, tokens, indices and annotation class),
        audit (without its reason) and status."""
        line = self._impl.get(key)
        if line is None:
            return None
        record = json.loads(line)
        return _training_fields(record) if self.kind == "server (training view)" else record

    def stats(self) -> dict:
        """The cache's counters: cache_hits and cache_misses (keys a fetch found in the cache or
        not), source_calls (loads from the source), prefetched_keys, evictions, and expired
        (cache misses of keys whose cached miss had passed its miss_lifetime)."""
        return self._impl.stats()

    def dataset_prior(self, options):
        """The dataset confusion prior (Table 2b) from every record, cached per options.

        Needs every audit: an export or records, not a bank or a server (ValueError)."""
        key = options.to_json()
        if key not in self._prior:
            self._prior[key] = self._impl.dataset_prior(options)
        return self._prior[key]

    @property
    def origin(self) -> str:
        return self._impl.origin

    @property
    def kind(self) -> str:
        """"export", "bank", "server (full view)", "server (training view)" or "records"."""
        return self._impl.kind

    def __repr__(self) -> str:
        """The kind, the origin and, when known without reading (an export, records), the
        number of records: <visa.AuditSource export 'audits.jsonl', 120 records>."""
        size = self._impl.size
        held = f", {size} records" if size >= 0 else ""
        return f"<visa.AuditSource {self.kind} {self.origin!r}{held}>"
