"""Issue 27 re-check: a sweep resumed over damaged member files.

A member file whose record is not an object, has no known status, or a peak that is not a
finite number is computed again (said, naming the file); a member's path that is a
folder, or a file holding no member of this sweep, is refused naming ``out`` before any
member runs.  Against 4311317, 7 of 12 such files ended in tracebacks (AttributeError,
KeyError, IsADirectoryError after the member was computed) and a NaN peak was taken as a
finished member (the table's ratio became nan)."""
from __future__ import annotations

import json
import shutil

import pytest

from mps.sweep import sweep

S = dict(l0s=[0.1], pond="on", count=2, t_end=0.05, backend="numpy", plot=False, workers=1)
NAME = "l0=0.1_pond_0000.json"


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    out = tmp_path_factory.mktemp("base")
    sweep(out=str(out), **S)
    return out


def _damage(base, tmp_path, body):
    out = tmp_path / "o"
    shutil.copytree(base, out)
    p = out / "members" / NAME
    if body is None:
        p.unlink()
        p.mkdir()
    else:
        p.write_text(body)
    return out


def _good(base):
    return json.loads((base / "members" / NAME).read_text())


@pytest.mark.parametrize("case", ["no record", "record null", "record list",
                                  "status missing", "peak string", "peak nan", "empty",
                                  "binary"])
def test_a_damaged_member_file_is_computed_again(case, base, tmp_path, capsys):
    d = _good(base)
    rec = d["record"]
    body = {"no record": json.dumps({"spec": d["spec"]}),
            "record null": json.dumps(dict(d, record=None)),
            "record list": json.dumps(dict(d, record=[1])),
            "status missing": json.dumps(dict(d, record={k: v for k, v in rec.items()
                                                         if k != "status"})),
            "peak string": json.dumps(dict(d, record=dict(rec, peak_ratio="x"))),
            "peak nan": json.dumps(dict(d, record=dict(rec, peak_ratio=float("nan")))),
            "empty": "", "binary": "\x00\x01"}[case]
    out = _damage(base, tmp_path, body)
    table = sweep(out=str(out), **S)
    assert table["this_run"]["members_run"] == 1
    assert table["rows"][0]["pond"]["finished"] == 2
    assert NAME in capsys.readouterr().err                 # said, naming the file
    again = json.loads((out / "members" / NAME).read_text())["record"]
    assert again["digest"] == _good(base)["record"]["digest"]         # the same member


@pytest.mark.parametrize("case", ["folder", "list", "spec missing"])
def test_a_path_holding_no_member_of_this_sweep_is_refused(case, base, tmp_path):
    d = _good(base)
    body = {"folder": None, "list": "[1]",
            "spec missing": json.dumps({"record": d["record"]})}[case]
    out = _damage(base, tmp_path, body)
    with pytest.raises(ValueError, match="out="):
        sweep(out=str(out), fn=_never, **S)


def _never(spec):
    raise AssertionError("a member ran")
