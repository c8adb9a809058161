#!/usr/bin/python3
"""grpc.health.v1 and server reflection on a real duetd, checked with Debian's python3-grpcio.

The requests are encoded by hand from the two services' public .proto definitions, so this
test shares no code with the server: it only sees what is on the wire.
Usage: introspection_test.py BUILD_DIR
"""
import os
import socket
import subprocess
import sys
import tempfile
import time

import grpc


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def length_delimited(field, payload):
    assert len(payload) < 128
    return bytes([(field << 3) | 2, len(payload)]) + payload


def main():
    build = sys.argv[1]
    port = free_port()
    root = tempfile.mkdtemp(prefix="duet-introspection.")
    log = open(os.path.join(root, "duetd.log"), "w")
    daemon = subprocess.Popen([os.path.join(build, "daemon", "duetd"), "--listen", f"127.0.0.1:{port}",
                               "--root", os.path.join(root, "takes")], stdout=log, stderr=log)
    failures = []
    try:
        channel = grpc.insecure_channel(f"127.0.0.1:{port}")
        grpc.channel_ready_future(channel).result(timeout=20)
        identity = lambda b: b

        check = channel.unary_unary("/grpc.health.v1.Health/Check", request_serializer=identity,
                                    response_deserializer=identity)
        # HealthCheckRequest{service = "duet.v1.Studio"} -> HealthCheckResponse{status = SERVING (1)}
        reply = check(length_delimited(1, b"duet.v1.Studio"), timeout=5)
        if reply != b"\x08\x01":
            failures.append(f"health of duet.v1.Studio: {reply!r}, want SERVING")
        reply = check(b"", timeout=5)
        if reply != b"\x08\x01":
            failures.append(f"overall health: {reply!r}, want SERVING")
        try:
            check(length_delimited(1, b"no.such.Service"), timeout=5)
            failures.append("health of an unknown service did not fail")
        except grpc.RpcError as e:
            if e.code() != grpc.StatusCode.NOT_FOUND:
                failures.append(f"unknown service: {e.code()}, want NOT_FOUND")

        info = channel.stream_stream("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                     request_serializer=identity, response_deserializer=identity)
        # ServerReflectionRequest{list_services = ""} (field 7)
        replies = list(info(iter([length_delimited(7, b"")]), timeout=5))
        listing = b"".join(replies)
        for name in (b"duet.v1.Studio", b"grpc.health.v1.Health"):
            if name not in listing:
                failures.append(f"reflection does not list {name.decode()}: {listing!r}")
        # ServerReflectionRequest{file_containing_symbol = "duet.v1.Studio"} (field 4)
        replies = list(info(iter([length_delimited(4, b"duet.v1.Studio")]), timeout=5))
        if b"duet/v1/studio.proto" not in b"".join(replies):
            failures.append("reflection does not serve duet/v1/studio.proto")
    finally:
        daemon.terminate()
        code = daemon.wait(timeout=30)
        if code != 0:
            failures.append(f"duetd exited {code} on SIGTERM")
    for f in failures:
        print("FAIL:", f)
    print("introspection: ok" if not failures else "introspection: FAILED")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
