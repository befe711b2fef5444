"""The run log's file format, both ways round: what the recorder writes (MCAP, protobuf
schemas embedded) is read back here in one streaming pass that needs no footer or index, so
the launcher can check the log it made and services/logs can read any log, torn or foreign."""
from dataclasses import dataclass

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
