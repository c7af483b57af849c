"""Where the audits come from: an export (JSONL of audit records, `visa export`), a bank
directory (read-only; each frame's keys fetched in one batch and cached), or records in memory.

    audits = visa.AuditSource.from_bank("bank/")
    audits.prefetch(frame.audit_keys())   # VisaLoss does this for every frame it sees
    audits.get("6dd2cbf4...")             # the record as a dict, or None

A running audit server is not a source yet: the C++ gRPC fetcher it needs does not exist.
"""

import json

from visa import _core


class AuditSource:
    """A read-only set of audit records keyed by audit key. Not thread-safe."""

    def __init__(self, impl):
        self._impl = impl
        self._prior = {}

    @classmethod
    def from_jsonl(cls, path):
        """Every record of an export file. ValueError names the file and line of a bad one."""
        return cls(_core.AuditSource.from_jsonl(str(path)))

    @classmethod
    def from_bank(cls, directory):
        """A bank directory opened read-only. KeyError when no bank is there."""
        return cls(_core.AuditSource.from_bank(str(directory)))

    @classmethod
    def from_records(cls, records):
        """Records given as dicts (the export's JSON form) or JSON strings."""
        lines = [r if isinstance(r, str) else json.dumps(r) for r in records]
        return cls(_core.AuditSource.from_json_records(lines))

    def prefetch(self, keys):
        """Makes the records of these keys available (one batch read for a bank)."""
        self._impl.prefetch(list(keys))

    def get(self, key):
        """The record under `key` as a dict, or None (for a bank: after prefetch)."""
        line = self._impl.get(key)
        return None if line is None else json.loads(line)

    def records(self):
        """Every record held (the whole export; what a bank has fetched so far), by key."""
        return [json.loads(line) for line in self._impl.records_json()]

    def dataset_prior(self, options):
        """The dataset confusion prior (Table 2b) from the records held, cached per options."""
        key = options.to_json()
        if key not in self._prior:
            self._prior[key] = self._impl.dataset_prior(options)
        return self._prior[key]

    def __len__(self):
        return self._impl.cached

    @property
    def origin(self):
        return self._impl.origin

    def __repr__(self):
        return f"<visa.AuditSource {self.origin!r}: {len(self)} records held>"
