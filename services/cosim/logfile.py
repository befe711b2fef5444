"""The run log's file format, both ways round: what the recorder writes (MCAP, protobuf
schemas embedded) is read back here in one streaming pass that needs no footer or index, so
the launcher can check the log it made and services/logs can read any log, torn or foreign."""
from dataclasses import dataclass
from pathlib import Path

from mcap_protobuf.decoder import DecoderFactory


@dataclass
class Record:
    topic: str
    log_time: int      # ns
    sequence: int      # the step
    schema: str
    data: bytes
    msg: object        # decoded protobuf message


class _Scan:
    """One pass over an MCAP file's records in file order (mcap's StreamReader), decoding each
    message with the schema its channel names: what every reader of this module builds on. It
    needs no footer or index, so a log cut short by a crash, a kill or a full disk gives every
    message up to its last complete record. A foreign file reads for what it is: channels
    whose encoding we cannot decode (JSON, ...) keep their raw bytes with msg None."""

    def __init__(self, path, topics=None, want_messages=True):
        from mcap.records import Channel, Footer, Message, Metadata, Schema
        from mcap.stream_reader import StreamReader
        self.path, self.records, self.metadata = path, [], {}
        self.complete, self.error, self.channels = False, None, {}
        self.counts = {}  # topic -> messages in the file (all topics, decoded or not)
        schemas, decoders = {}, {}
        factory = DecoderFactory()
        with open(path, "rb") as f:
            try:
                for rec in StreamReader(f, skip_magic=False).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        self.channels[rec.id] = rec
                        schema = schemas.get(rec.schema_id)
                        try:
                            decoders[rec.id] = (schema, factory.decoder_for(rec.message_encoding, schema))
                        except Exception:  # a schema we cannot build: keep the raw bytes
                            decoders[rec.id] = (schema, None)
                    elif isinstance(rec, Message) and want_messages:
                        ch = self.channels.get(rec.channel_id)
                        if ch is not None:
                            self.counts[ch.topic] = self.counts.get(ch.topic, 0) + 1
                        if ch is None or (topics is not None and not any(t in ch.topic for t in topics)):
                            continue
                        schema, decode = decoders.get(rec.channel_id, (None, None))
                        msg = None
                        if decode is not None:
                            try:
                                msg = decode(rec.data)
                            except Exception:
                                msg = None
                        self.records.append(Record(ch.topic, rec.log_time, rec.sequence,
                                                   schema.name if schema else "", rec.data, msg))
                    elif isinstance(rec, Metadata):
                        self.metadata.update(rec.metadata)
                    elif isinstance(rec, Footer):
                        self.complete = True
            except Exception as e:  # the torn end (EndOfFile, a cut record, a bad CRC)
                self.error = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
        self.lost = None if self.complete else self.error or "no footer"


def log_segments(run_dir) -> list:
    """A run's log files in order: run.mcap, then run.resume1.mcap, run.resume2.mcap, ...
    (one per `ditch resume`)."""
    run_dir = Path(run_dir)
    out = [run_dir / "run.mcap"] if (run_dir / "run.mcap").is_file() else []
    i = 1
    while (run_dir / f"run.resume{i}.mcap").is_file():
        out.append(run_dir / f"run.resume{i}.mcap")
        i += 1
    return out


def segments_of(path) -> list:
    """The files that make up the log at path: a run folder or any segment of a resumed run
    gives all its segments in order; any other file is one log by itself."""
    p = Path(path)
    if p.is_dir():
        return log_segments(p)
    segs = log_segments(p.parent)
    if len(segs) > 1 and any(s.name == p.name for s in segs):
        return segs
    return [p]


class _Joined:
    """The segments of a resumed run read as one log (the attributes of _Scan). A segment
    written by a resume starts at the checkpoint step K it names (metadata resume.step); the
    segment before it ran on past K until it stopped, so its messages of steps >= K are
    dropped: the resumed run wrote those again. Metadata is the first segment's, channels all
    of theirs; complete and lost are the last segment's (an earlier one is torn by nature
    when its run was killed)."""

    def __init__(self, paths, topics=None, want_messages=True):
        parts = [_Scan(p, topics, want_messages) for p in paths]
        self.path, self.segments = paths[0], parts
        self.records, self.channels, self.metadata = [], {}, dict(parts[0].metadata)
        starts = [int(sc.metadata["resume.step"]) if "resume.step" in sc.metadata else None
                  for sc in parts]
        for i, sc in enumerate(parts):
            # cut at the earliest start of any later segment (one that never got as far as its
            # metadata, killed in its first moment, holds nothing and cuts nothing)
            later = [k for k in starts[i + 1:] if k is not None]
            cut = min(later) if later else None
            self.records += [r for r in sc.records if cut is None or r.sequence < cut]
            self.channels.update({(i, k): ch for k, ch in sc.channels.items()})
        self.metadata["segments"] = str(len(parts))
        self.resumed_at = [k if k is not None else -1 for k in starts[1:]]
        self.complete, self.error, self.lost = parts[-1].complete, parts[-1].error, parts[-1].lost


def scan_log(path, topics=None, want_messages=True):
    """One log, whole: a single file (_Scan) or the segments of a resumed run (_Joined)."""
    segs = segments_of(path)
    if len(segs) == 1:
        return _Scan(segs[0], topics, want_messages)
    return _Joined(segs, topics, want_messages)
