"""The results cache's record entries (`app.cache.ResultCache.put_record`/`get_record`):
the web build keeps its ensemble members' JSON records there, validated like the
dashboard's `Result` entries (key, description, SHA-256 digest); a bad one is moved aside
into rejected/ and run again, never served."""
from __future__ import annotations

import json

import pytest

from app.cache import ResultCache, record_digest, record_key

RECORD = dict(index=1, seed=0, jitter=1e-6, tag="s8.0-pond", status="ok", message="",
              peak_q_in=0.4123456789012345, t_peak_in=1.1, peak_q_weir=0.5,
              t_peak_weir=1.5, peak_ratio=0.5 / 0.4123456789012345,
              hydrograph=dict(t=[0.05, 0.15], sections=[4.0, 6.02], q=[[0.0, 0.1], [0.0, 0.2]]))
DESC = dict(member={"run": {"scene": "weir"}, "index": 1}, engine="e1")


@pytest.fixture
def stored(tmp_path):
    c = ResultCache(tmp_path)
    key = record_key(DESC)
    c.put_record(key, RECORD, DESC)
    return c, key


def test_a_record_comes_back_exactly(stored):
    c, key = stored
    assert c.get_record(key, DESC) == RECORD            # floats survive JSON bit for bit
    assert record_key(DESC) == record_key(json.loads(json.dumps(DESC)))
    assert record_key(DESC) != record_key(dict(DESC, engine="e2"))


def edit(c, key, fn):
    p = c.record_path(key)
    data = json.loads(p.read_text())
    fn(data)
    p.write_text(json.dumps(data))


@pytest.mark.parametrize("case", ["an edited peak", "another key", "another description",
                                  "not a finished run", "garbage", "a folder"])
def test_a_bad_record_is_moved_aside_not_served(stored, case):
    c, key = stored
    if case == "an edited peak":
        edit(c, key, lambda d: d["record"].update(peak_ratio=9.9))
    elif case == "another key":
        edit(c, key, lambda d: d["cache_entry"].update(key="0" * 32))
    elif case == "another description":
        edit(c, key, lambda d: d["cache_entry"].update(description=dict(DESC, engine="e0")))
    elif case == "not a finished run":
        bad = dict(RECORD, status="failed")
        edit(c, key, lambda d: d.update(record=bad) or d["cache_entry"].update(
            digest=record_digest(bad)))
    elif case == "garbage":
        c.record_path(key).write_bytes(b"\x00{oops")
    else:
        c.record_path(key).unlink()
        c.record_path(key).mkdir()
    assert c.get_record(key, DESC) is None
    assert not c.record_path(key).exists()
    assert len(list((c.folder / "rejected").iterdir())) == 1
    c.put_record(key, RECORD, DESC)                     # run again, stored good
    assert c.get_record(key, DESC) == RECORD


def test_no_record_is_none(tmp_path):
    assert ResultCache(tmp_path).get_record(record_key(DESC), DESC) is None
