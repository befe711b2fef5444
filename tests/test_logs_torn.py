"""Logs cut short (a crash, a kill, a full disk, a truncated copy) read up to their last
complete message, say how far they got, and foreign MCAP files read for what they are."""
import json

import pytest

from services.logs.info import info
from services.logs.read import LogError, last_step, metadata, records, scan
from services.cosim.launcher import launch


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tornlog")
    res = launch("cube-drop-2d", {"sph.dp": 0.1, "time.end": 0.3}, out_dir=str(tmp), quiet=True)
    assert res.ok, res.message
    return res.log


def test_a_complete_log_reads_whole(log):
    recs, complete = records(log)
    assert complete and recs
    assert "scene" in metadata(log)


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.9, 0.999])
def test_a_torn_log_gives_every_message_before_the_cut(log, tmp_path, keep):
    data = open(log, "rb").read()
    whole, _ = records(log)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * keep)])
    recs, complete = records(cut)
    assert not complete
    assert 0 < len(recs) <= len(whole)
    if keep <= 0.6:  # (a cut in the summary and index at the end may lose no message)
        assert len(recs) < len(whole)
    # what was read is the head of the complete log, message for message
    assert [(r.topic, r.data) for r in recs] == [(r.topic, r.data) for r in whole[:len(recs)]]
    step, t = last_step(recs)
    assert step is not None and t >= 0
    text = info(cut)
    assert "torn" in text and f"up to step {step}" in text
    assert "scene" in metadata(cut)  # metadata is written first: it survives the cut


def test_a_foreign_mcap_reads_for_what_it_is(tmp_path):
    from mcap.writer import Writer
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("pose", "jsonschema", b"{}")
        cid = w.register_channel("/pose", "json", sid)
        for k in range(5):
            w.add_message(cid, log_time=k, publish_time=k, data=json.dumps({"k": k}).encode(),
                          sequence=k)
        w.finish()
    sc = scan(path)
    assert sc.complete and len(sc.records) == 5 and all(r.msg is None for r in sc.records)
    assert "torn" not in info(path) and "/pose" in info(path)


def test_a_file_with_no_message_is_an_error(tmp_path, log):
    cut = tmp_path / "head.mcap"
    cut.write_bytes(open(log, "rb").read()[:40])
    with pytest.raises(LogError, match="no complete message"):
        info(cut)
    with pytest.raises(LogError, match="not an MCAP"):
        records(tmp_path / "x.mcap") if (tmp_path / "x.mcap").write_bytes(b"hello") else None
