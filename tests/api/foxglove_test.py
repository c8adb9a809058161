#!/usr/bin/python3
"""The live studio through duetd --foxglove, seen by a real WebSocket client (Debian's
python3-websockets) that follows the Foxglove WebSocket protocol v1 and shares no code with the
server: serverInfo first, then advertise; subscribe; binary Message Data with the subscription
id, decoded with the schemas the advertisement carries (protobuf FileDescriptorSets); the
`time` clock; refused requests; a client that stops reading closed with 1008.
Usage: foxglove_test.py BUILD_DIR
"""
import asyncio
import base64
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PROTOCOL = "foxglove.websocket.v1"
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print("FAIL:", what, flush=True)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def message_class(channel):
    """The protobuf class of a channel, built from the schema in its advertisement."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.MessageFactory(pool).GetPrototype(pool.FindMessageTypeByName(channel["schemaName"]))


def jpeg_size(data):
    """(width, height) from a JPEG's SOF marker, or None when it is not a whole JPEG."""
    if data[:2] != b"\xff\xd8" or data[-2:] != b"\xff\xd9":
        return None
    i = 2
    while i + 9 < len(data):
        if data[i] != 0xFF:
            return None
        marker, length = data[i + 1], struct.unpack(">H", data[i + 2:i + 4])[0]
        if marker in (0xC0, 0xC1, 0xC2):
            h, w = struct.unpack(">HH", data[i + 5:i + 9])
            return w, h
        i += 2 + length
    return None


async def connect(url, **kw):
    deadline = time.monotonic() + 30
    while True:
        try:
            return await websockets.connect(url, subprotocols=[PROTOCOL], max_size=None, **kw)
        except (OSError, websockets.exceptions.InvalidHandshake):
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)


async def session(url):
    ws = await connect(url)
    check(ws.subprotocol == PROTOCOL, f"subprotocol {ws.subprotocol}")
    info = json.loads(await ws.recv())
    check(info.get("op") == "serverInfo", f"first message {info.get('op')}, want serverInfo")
    check("time" in info.get("capabilities", []), "serverInfo does not offer the time capability")
    adv = json.loads(await ws.recv())
    check(adv.get("op") == "advertise", f"second message {adv.get('op')}, want advertise")
    channels = {c["topic"]: c for c in adv["channels"]}
    want = {"/A/face": "foxglove.CompressedImage", "/A/depth": "foxglove.RawImage", "/A/audio": "foxglove.RawAudio",
            "/B/face": "foxglove.CompressedImage", "/mocap": "foxglove.FrameTransforms",
            "/timecode": None, "/meters": None, "/health": None}
    for topic, schema in want.items():
        check(topic in channels, f"no channel {topic} in {sorted(channels)}")
        if topic in channels and schema:
            check(channels[topic]["encoding"] == "protobuf" and channels[topic]["schemaName"] == schema,
                  f"{topic}: {channels[topic]['encoding']} {channels[topic]['schemaName']}")
    classes = {t: message_class(c) for t, c in channels.items() if c["encoding"] == "protobuf"}

    subs = {11: "/A/face", 12: "/A/depth", 13: "/A/audio", 14: "/mocap", 15: "/meters", 16: "/timecode"}
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
        {"id": sid, "channelId": channels[t]["id"]} for sid, t in subs.items()]}))
    # A subscription to a channel that does not exist is refused with a status message.
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 99, "channelId": 9999}]}))
    await ws.send(json.dumps({"op": "setParameters", "parameters": []}))

    # Rates are counted over 3 s of the messages' own log times, not of this client's wall
    # clock: a loaded machine can starve this reader for a while without the server having sent
    # less. Reading goes on until every counted topic spans 3 s (or 30 s of wall time pass).
    got = {t: [] for t in subs.values()}
    statuses, times, other = [], [], []
    span = 3 * 10**9

    def spanned():
        return all(got[t] and got[t][-1][0] - got[t][0][0] >= span
                   for t in ("/A/face", "/A/depth", "/A/audio", "/mocap", "/meters", "/timecode")) \
            and times and times[-1] - times[0] >= span

    end = time.monotonic() + 30
    while time.monotonic() < end and not spanned():
        m = await asyncio.wait_for(ws.recv(), 5)
        if isinstance(m, str):
            j = json.loads(m)
            if j.get("op") == "status":
                statuses.append(j)
            continue
        if m[0] == 0x02:
            times.append(struct.unpack("<Q", m[1:9])[0])
            continue
        check(m[0] == 0x01, f"binary opcode {m[0]}")
        sid, log_time = struct.unpack("<IQ", m[1:13])
        if sid not in subs:
            other.append(sid)
            continue
        got[subs[sid]].append((log_time, m[13:]))
    check(spanned(), "30 s of reading did not bring 3 s of every subscribed topic")
    # Finding 12 of the commands issue: a channel's message times never go back in send order
    # (both actors' meters share /meters).
    for t, msgs in got.items():
        back = sum(1 for a, b in zip(msgs, msgs[1:]) if b[0] < a[0])
        check(back == 0, f"{t}: message times went back {back} times in {len(msgs)} messages")
    for t in got:
        got[t] = [m for m in got[t] if m[0] < got[t][0][0] + span] if got[t] else []
    times = [t for t in times if t < times[0] + span] if times else []
    check(not other, f"messages for subscriptions never made: {set(other)}")
    check(len(statuses) >= 2, f"{len(statuses)} status messages, want the refused subscription and setParameters")
    check(any("9999" in s.get("message", "") for s in statuses), f"no status naming channel 9999: {statuses}")
    check(len(times) >= 20, f"{len(times)} time messages in 3 s")

    faces = got["/A/face"]
    check(30 <= len(faces) <= 50, f"{len(faces)} face images in 3 s (15 a second)")
    for t, payload in faces[:5]:
        img = classes["/A/face"].FromString(payload)
        check(img.format == "jpeg", f"face format {img.format}")
        size = jpeg_size(img.data)
        check(size is not None and size[0] <= 320, f"face JPEG size {size}")
        stamp = img.timestamp.seconds * 10**9 + img.timestamp.nanos
        # The message time is the image's own, held back only where it would have gone back.
        check(0 <= t - stamp < 5 * 10**6, f"face timestamp {stamp} != message time {t}")
    depths = got["/A/depth"]
    check(len(depths) >= 30, f"{len(depths)} depth images")
    if depths:
        d = classes["/A/depth"].FromString(depths[0][1])
        check(d.encoding == "16UC1" and d.step == 2 * d.width and len(d.data) == d.step * d.height and d.width <= 320,
              f"depth {d.encoding} {d.width}x{d.height} step {d.step} bytes {len(d.data)}")
    audio = got["/A/audio"]
    pcm = b""
    for _, payload in audio:
        a = classes["/A/audio"].FromString(payload)
        check(a.format == "pcm-s16" and a.sample_rate == 16000 and a.number_of_channels == 1,
              f"audio {a.format} {a.sample_rate} {a.number_of_channels}")
        check(len(a.data) % 2 == 0 and len(a.data) <= 1600, f"audio chunk of {len(a.data)} bytes")
        pcm += a.data
    samples = struct.unpack(f"<{len(pcm) // 2}h", pcm)
    check(len(samples) >= 16000 * 2.5, f"{len(samples)} samples of audio in 3 s")
    check(max((abs(s) for s in samples), default=0) > 100, "the live microphone is silent")
    mocap = got["/mocap"]
    check(80 <= len(mocap) <= 100, f"{len(mocap)} mocap frames in 3 s (30 a second)")
    if mocap:
        tf = classes["/mocap"].FromString(mocap[-1][1])
        hips = [t for t in tf.transforms if t.child_frame_id == "A_Hips"]
        check(len(tf.transforms) == 38 and len(hips) == 1, f"{len(tf.transforms)} transforms")
        if hips:
            check(abs(hips[0].translation.x - 1.0) < 0.05 and abs(hips[0].translation.z - 0.93) < 0.03,
                  f"A_Hips at {hips[0].translation}")
    meters = [json.loads(p) for _, p in got["/meters"]]
    check(len(meters) >= 100, f"{len(meters)} meter updates in 3 s (20 a second per actor)")
    check(all(len(m["mics"]) == 2 for m in meters), "a meter update without both microphones")
    tcs = [json.loads(p) for _, p in got["/timecode"]]
    check(len(tcs) >= 20 and all(t["lock"] == "locked" for t in tcs[-10:]), f"{len(tcs)} timecode updates")
    # The message times are on the clock the time messages give.
    if times and faces:
        check(abs(faces[-1][0] - times[-1]) < 10**9, f"face time {faces[-1][0]} far from the clock {times[-1]}")

    # Unsubscribed: the faces stop while the other topics go on. What the server sent before it
    # read the unsubscribe may still be in this client's socket, so the check is that after the
    # last face another 1.5 s of mocap arrives with no face among it.
    await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [11]}))
    last_face, mocap_after = None, []
    end = time.monotonic() + 20
    while time.monotonic() < end and not (mocap_after and mocap_after[-1] - mocap_after[0] >= 1.5 * 10**9):
        m = await asyncio.wait_for(ws.recv(), 5)
        if not isinstance(m, bytes) or m[0] != 0x01:
            continue
        sid, log_time = struct.unpack("<IQ", m[1:13])
        if sid == 11:
            last_face, mocap_after = log_time, []
        elif sid == 14:
            mocap_after.append(log_time)
    check(mocap_after and mocap_after[-1] - mocap_after[0] >= 1.5 * 10**9,
          f"faces still arrive after unsubscribing (last at {last_face})")
    await ws.close()


async def refused(url):
    try:
        ws = await websockets.connect(url, subprotocols=["something.else"])
        await ws.close()
        check(False, "a client without the foxglove subprotocol was accepted")
    except websockets.exceptions.InvalidStatusCode as e:
        check(e.status_code == 400, f"wrong subprotocol: HTTP {e.status_code}, want 400")


async def stalled(url):
    """A client that subscribes to the heavy channels and stops reading is closed with 1008: a
    second client watches /health until the server says it closed one for being slow, then the
    stalled one reads again and finds the close frame behind what it had not read."""
    ws = await connect(url, max_queue=1, read_limit=2**16)
    json.loads(await ws.recv())
    adv = json.loads(await ws.recv())
    ids = {c["topic"]: c["id"] for c in adv["channels"]}
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
        {"id": i, "channelId": ids[t]} for i, t in enumerate(["/A/depth", "/B/depth", "/A/face", "/B/face", "/mocap"])]}))
    ws.transport.pause_reading()
    watcher = await connect(url)
    await watcher.recv()
    await watcher.recv()
    await watcher.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": ids["/health"]}]}))
    closed_slow = 0
    end = time.monotonic() + 40
    while time.monotonic() < end and closed_slow == 0:
        m = await asyncio.wait_for(watcher.recv(), 5)
        if isinstance(m, bytes) and m[0] == 0x01:
            closed_slow = json.loads(m[13:])["foxglove"]["closed_slow"]
    await watcher.close()
    check(closed_slow == 1, f"the server closed {closed_slow} slow clients, want 1")
    ws.transport.resume_reading()
    code = None
    try:
        while True:
            await asyncio.wait_for(ws.recv(), 10)
    except websockets.exceptions.ConnectionClosed as e:
        code = e.rcvd.code if e.rcvd else None
    except asyncio.TimeoutError:
        code = "still open"
    check(code == 1008, f"a client that stopped reading ended with {code}, want close code 1008")


def main():
    build = sys.argv[1]
    port, fox = free_port(), free_port()
    root = tempfile.mkdtemp(prefix="duet-foxglove.")
    log = open(os.path.join(root, "duetd.log"), "w")
    daemon = subprocess.Popen([os.path.join(build, "daemon", "duetd"), "--listen", f"127.0.0.1:{port}",
                               "--root", os.path.join(root, "takes"), "--foxglove", f"127.0.0.1:{fox}",
                               "--no-preview"], stdout=log, stderr=log)
    url = f"ws://127.0.0.1:{fox}"
    try:
        asyncio.run(session(url))
        asyncio.run(refused(url))
        asyncio.run(stalled(url))
    finally:
        daemon.terminate()
        code = daemon.wait(timeout=30)
        check(code == 0, f"duetd exited {code} on SIGTERM")
    if failures:
        print(open(os.path.join(root, "duetd.log")).read()[-3000:])
    print("foxglove: ok" if not failures else f"foxglove: FAILED ({len(failures)})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
