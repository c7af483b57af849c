"""Audits that arrive while a trainer reads: sources opened on a real `visa serve` (and on its
bank, from this process while the server writes it) before any crop is audited, then crops
submitted with `visa submit` and audited by the server against the VLM simulator. A source sees
the new audits once its misses have passed their lifetime, or after refresh(); with no lifetime
it keeps its misses until refresh()."""

import math
import time

import pytest

import serving
import visa
from serving import READER


@pytest.fixture(scope="module")
def generating(tmp_path_factory):
    with serving.generating_server(tmp_path_factory.mktemp("arriving")) as s:
        yield s


def _until_found(source, keys, what):
    """Fetches `keys` until none is missing (polled; the deadline only bounds a hang)."""
    deadline = time.monotonic() + 120
    missing = source.fetch(keys)
    while missing and time.monotonic() < deadline:
        time.sleep(0.05)
        missing = source.fetch(keys)
    assert not missing, f"{what}: still missing after the audits were made: {missing}"


def test_sources_opened_before_the_audits_see_them_after_the_lifetime_or_a_refresh(generating):
    keys = generating["keys"]
    address, bank = generating["address"], generating["bank"]
    short = {"server": visa.AuditSource.from_server(address, token=READER, miss_lifetime=0.2),
             "bank": visa.AuditSource.from_bank(bank, miss_lifetime=0.2)}
    kept = {"server": visa.AuditSource.from_server(address, token=READER, miss_lifetime=None),
            "bank": visa.AuditSource.from_bank(bank, miss_lifetime=math.inf)}
    default = visa.AuditSource.from_bank(bank)
    for source in [*short.values(), *kept.values(), default]:
        assert source.fetch(keys) == keys, "nothing is audited yet"

    serving.submit(generating)  # the server audits them while the sources below read
    for name, source in short.items():
        _until_found(source, keys, f"{name} source with miss_lifetime=0.2")
        assert source.stats()["expired"] > 0, "found by asking again for expired misses"

    for name, source in kept.items():
        assert source.fetch(keys) == keys, f"{name}: no lifetime keeps the misses"
        assert source.stats()["source_calls"] == 1, f"{name}: all from the cache"
        source.refresh()
        assert source.fetch(keys) == [], f"{name}: refresh() drops the cached misses"
        assert source.stats()["source_calls"] == 2
    # The default lifetime (30 s) has not passed: refresh() is what makes it ask again.
    assert default.fetch(keys) == keys
    default.refresh()
    assert default.fetch(keys) == []
    for k in keys:
        assert kept["server"].get(k) == kept["bank"].get(k) == short["bank"].get(k), k


def test_refresh_keeps_records_unless_asked(generating):
    keys = generating["keys"]
    source = visa.AuditSource.from_bank(generating["bank"], miss_lifetime=None)
    serving.submit(generating)  # already known crops: nothing changes, the call is harmless
    _until_found(visa.AuditSource.from_bank(generating["bank"], miss_lifetime=0), keys, "bank")
    assert source.fetch(keys) == []
    usable = [k for k in keys if source.get(k)["status"] in ("valid", "repaired")]
    assert usable, "the simulator's answers include usable audits"
    calls = source.stats()["source_calls"]
    source.refresh()
    assert source.fetch(usable) == [] and source.stats()["source_calls"] == calls, \
        "valid and repaired records stay cached through refresh()"
    source.refresh(records=True)
    assert source.fetch(usable) == [] and source.stats()["source_calls"] == calls + 1, \
        "refresh(records=True) reads them again"


def test_a_negative_or_nan_lifetime_is_refused(generating):
    for bad in (-1, math.nan):
        with pytest.raises(ValueError, match="miss_lifetime"):
            visa.AuditSource.from_bank(generating["bank"], miss_lifetime=bad)
        with pytest.raises(ValueError, match="miss_lifetime"):
            visa.AuditSource.from_server(generating["address"], token=READER,
                                         miss_lifetime=bad)
