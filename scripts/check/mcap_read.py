#!/usr/bin/env python3
"""An independent reader of handclay recordings (Python's `mcap` with its protobuf decoder):
prints one JSON summary of a file's channels, message counts and bytes per topic, and checks
every message decodes — Foxglove's protobuf schemas through their embedded descriptors, the
JSON channel against its keys, the native channels against their schema's stated sizes.

usage: mcap_read.py FILE.mcap [--lenient]   (--lenient: a truncated file, read to its last chunk)
"""
import json
import sys

from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory


def layout(schema):
    fields = dict(l.split("=", 1) for l in schema.data.decode().splitlines() if "=" in l)
    return int(fields["size"]), int(fields.get("element_size", 0))


def stream(f):
    """Records in file order (chunks decompressed), for a file without its summary or footer."""
    schemas, channels = {}, {}
    for r in StreamReader(f, skip_magic=False).records:
        if isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, Channel):
            channels[r.id] = r
        elif isinstance(r, Message):
            c = channels[r.channel_id]
            yield schemas.get(c.schema_id), c, r


def main():
    path = sys.argv[1]
    lenient = "--lenient" in sys.argv
    out = {"channels": {}, "errors": [], "joints": {}, "joint_log_time": {},
           "first_log_time": {}, "last_log_time": {}}
    proto = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        if lenient:
            messages = stream(f)
        else:
            reader = make_reader(f, decoder_factories=[proto])
            summary = reader.get_summary()
            out["summary_channels"] = len(summary.channels) if summary else 0
            out["metadata"] = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            messages = reader.iter_messages(log_time_order=False)
        try:
            for schema, channel, message in messages:
                c = out["channels"].setdefault(channel.topic, {
                    "schema": schema.name if schema else None,
                    "schema_encoding": schema.encoding if schema else None,
                    "message_encoding": channel.message_encoding,
                    "count": 0, "bytes": 0})
                c["count"] += 1
                out["last_log_time"][channel.topic] = max(message.log_time, out["last_log_time"].get(channel.topic, 0))
                out["first_log_time"][channel.topic] = min(message.log_time, out["first_log_time"].get(channel.topic, message.log_time))
                c["bytes"] += len(message.data)
                enc = channel.message_encoding
                if enc == "protobuf":
                    dec = decoders.get(channel.id)
                    if dec is None:
                        dec = decoders[channel.id] = proto.decoder_for(enc, schema)
                    msg = dec(message.data)
                    if schema.name == "foxglove.RawImage" and len(msg.data) != msg.width * msg.height:
                        out["errors"].append(f"{channel.topic}: image of {len(msg.data)} bytes")
                elif enc == "json" and channel.topic == "/hand/dimensions":
                    j = json.loads(message.data)
                    if len(j.get("dimensions", {})) != 31 or len(j.get("sigma", {})) != 31:
                        out["errors"].append(f"{channel.topic}: dimensions without 31 values and sigmas")
                    out.setdefault("dimensions", []).append(j)
                elif enc == "json":
                    j = json.loads(message.data)
                    if len(j.get("dof", {})) != 31 or "observed" not in j or "state" not in j:
                        out["errors"].append(f"{channel.topic}: joints without 31 dof/observed/state")
                    out["joints"][str(j["sequence"])] = j["dof"]
                    out["joint_log_time"][str(j["sequence"])] = message.log_time
                elif enc == "handclay.repr-c":
                    size, elem = layout(schema)
                    n = len(message.data)
                    ok = n == size if elem == 0 else (n >= size and (n - size) % elem == 0)
                    if not ok:
                        out["errors"].append(f"{channel.topic}: {n} bytes for {schema.name}")
                else:
                    out["errors"].append(f"{channel.topic}: unknown encoding {enc}")
        except Exception as e:  # a truncated file ends in an error: report where reading stopped
            if not lenient:
                raise
            out["stopped"] = f"{type(e).__name__}: {e}"
    print(json.dumps(out))


if __name__ == "__main__":
    main()
