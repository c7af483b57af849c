"""Where the audits come from: an export (JSONL of audit records, `visa export`), a bank
directory (read-only; each frame's keys fetched in one batch and cached), or records in memory.

    audits = visa.AuditSource.from_bank("bank/")
    audits.prefetch(next_frame.audit_keys())  # background load of the next batch's keys
    audits.get("6dd2cbf4...")                 # the record as a dict, or None

This is the C++ trainer's AuditFetcher (LRU cache with negative caching, batched loads,
background prefetch); VisaLoss fetches every batch's keys in one call.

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
        """An export file, indexed at open. ValueError names the line of a bad record; KeyError
        when there is no such file."""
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

    def fetch(self, keys):
        """Makes these keys' records the current ones (cache first; one batch for the rest)."""
        self._impl.fetch(list(keys))

    def prefetch(self, keys):
        """Loads these keys into the cache in the background (e.g. the next batch's frames)."""
        self._impl.prefetch_async(list(keys))

    def wait_for_prefetches(self):
        self._impl.wait_for_prefetches()

    def get(self, key):
        """The record under `key` as a dict, or None."""
        line = self._impl.get(key)
        return None if line is None else json.loads(line)

    def stats(self):
        """The cache's counters: hits, misses, source_calls, prefetched_keys, evictions."""
        return self._impl.stats()

    def dataset_prior(self, options):
        """The dataset confusion prior (Table 2b) from every record, cached per options.

        Needs every audit: an export or records, not a bank (ValueError)."""
        key = options.to_json()
        if key not in self._prior:
            self._prior[key] = self._impl.dataset_prior(options)
        return self._prior[key]

    @property
    def origin(self):
        return self._impl.origin

    def __repr__(self):
        return f"<visa.AuditSource {self.origin!r}>"
