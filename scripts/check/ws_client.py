#!/usr/bin/env python3
"""A Foxglove WebSocket client (Python's `websockets`), independent of the server's code:
connects to ws://127.0.0.1:PORT with the `foxglove.sdk.v1` subprotocol, collects the channels
advertised, subscribes to the topics named, and counts the binary message-data frames that
arrive for them within the time limit. Prints one JSON line.

usage: ws_client.py PORT [--topics /hand/joints,/hand/skeleton] [--seconds 5] [--want 3]
"""
import argparse
import asyncio
import json
import struct
import time

import websockets


async def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("port", type=int)
    ap.add_argument("--topics", default="/hand/joints")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--want", type=int, default=3)
    a = ap.parse_args()
    wanted = a.topics.split(",")
    out = {"server": None, "advertised": {}, "received": {t: 0 for t in wanted}, "joints": None}
    deadline = time.monotonic() + a.seconds
    async with websockets.connect(f"ws://127.0.0.1:{a.port}", subprotocols=["foxglove.sdk.v1"],
                                  max_size=None) as ws:
        subs = {}
        while time.monotonic() < deadline:
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=max(0.05, deadline - time.monotonic()))
            except asyncio.TimeoutError:
                break
            if isinstance(msg, str):
                j = json.loads(msg)
                if j.get("op") == "serverInfo":
                    out["server"] = j.get("name")
                elif j.get("op") == "advertise":
                    new = []
                    for c in j["channels"]:
                        out["advertised"][c["topic"]] = {"schemaName": c.get("schemaName"),
                                                         "encoding": c.get("encoding")}
                        if c["topic"] in wanted and c["id"] not in subs.values():
                            sid = len(subs) + 1
                            subs[c["topic"]] = c["id"]
                            new.append({"id": sid, "channelId": c["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                        ids = {s["id"]: t for t, cid in subs.items() for s in new if s["channelId"] == cid}
                        out.setdefault("_sub", {}).update({str(k): v for k, v in ids.items()})
            else:
                # Message data: opcode 1, subscription id u32, log time u64, payload.
                if msg[0] == 1:
                    sid = struct.unpack_from("<I", msg, 1)[0]
                    topic = out.get("_sub", {}).get(str(sid))
                    if topic:
                        out["received"][topic] += 1
                        if topic == "/hand/joints" and out["joints"] is None:
                            out["joints"] = json.loads(msg[13:])
            if all(n >= a.want for n in out["received"].values()):
                break
    out.pop("_sub", None)
    print(json.dumps(out))


asyncio.run(main())
