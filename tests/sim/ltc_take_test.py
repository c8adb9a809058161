"""A take on house LTC and ALSA microphones in real time, without sound hardware.

jackd's dummy driver paces a JACK graph like a sound card; one JACK client (jack_studio.py)
writes LTC (its generator clock 50 ppm off the graph's) and both actors' main and backup
microphones sample-synchronously. duetd reads them through real alsa-lib with ALSA's `jack`
PCM plugin: house timecode from the `ltc` backend, microphones from the `alsa` backend. The test
knows which JACK sample sits under every LTC frame boundary, so it checks what is in the files:

- every BWF's first sample is the microphone sample under the start frame's LTC boundary.
  With --mics-ltc the LTC is also wired to a third input of each actor's microphone PCM
  (`mics.channels.ltc`): duetd then cuts each BWF on that interface's own sample clock, and the
  bar is 1 sample. Without it the cut goes through timestamps: on this rig each ALSA jack PCM is
  its own JACK client timed by read times (the plugin's htimestamp is the time of the call).
  With the house clock and the microphones fitted over the same window and the LTC line on the
  frames' first edges, 40 takes (two runs of 20) landed within 2 samples
  (docs/backend-timecode.md); that run is held to 6 (what runs on a busy machine reached);
- export/<actor>.wav holds exactly (E - S) * 48000 / 30 samples;
- the take's start timecode is what the LTC said at that sample;
- LTC pulled mid-take (a second take): the take completes, its streams are flagged
  free_running, and the house clock's relock is an event in take.json.

Usage: /usr/bin/python3 ltc_take_test.py BUILD_DIR [--mics-ltc] [--rate 30|29.97ndf|29.97df]
                                          [--takes N [--seconds S]]
(exit 0: pass; 77: skipped). --takes records N takes of S seconds (default 5) in a row instead of
the three above, each checked as the first one is and by `duetctl take verify`, and prints the
worst start offset over all of them.
DUET_KEEP=1 keeps the run's folder (with jackd.log and jack_truth.txt, the studio client's cycle
times); DUET_DEVICE_LOG=1 records uncompressed device logs for tests/sim/jack_timing.py.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import struct
import wave

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import jack_studio  # noqa: E402

RATE = jack_studio.RATE
# The read-time rig: with the LTC line fitted on the frames' first edges, 20 takes in a row twice
# landed within 2 samples at 30 fps on an idle machine, 3 at 29.97 DF, and 5-6 on a machine busy
# beside it (docs/backend-timecode.md); the bound is what the busy runs measured. Under heavy CPU load jackd's dummy driver misses
# cycles and re-anchors its clock ("XRun" in jackd.log, kept with DUET_KEEP=1) and the cut moves
# by 100 samples and more, so keep the machine idle (tests/sim/jack_timing.py analyses a kept run).
TOLERANCE_SAMPLES = 6
# With the LTC on an input of each microphone PCM the cut is on that PCM's sample clock: the LTC
# line's own fit (within a hundredth of a sample, LtcRoundTripTest) and rounding; 40 of 40 BWFs
# on the sample under the boundary in a 10-take run.
MICS_LTC_TOLERANCE_SAMPLES = 1


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_wav(path, expect_float=True):
    """Samples of a mono WAV as floats in [-1, 1); the mics are captured as FLOAT_LE and the BWF
    keeps that native format (IEEE float, format tag 3)."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:4] == b"RIFF" and data[8:12] == b"WAVE", path
    pos, tag, bits, samples = 12, None, None, None
    while pos + 8 <= len(data):
        cid, size = data[pos:pos + 4], struct.unpack("<I", data[pos + 4:pos + 8])[0]
        body = data[pos + 8:pos + 8 + size]
        if cid == b"fmt ":
            tag, bits = struct.unpack("<H", body[:2])[0], struct.unpack("<H", body[14:16])[0]
            if tag == 0xFFFE:  # WAVE_FORMAT_EXTENSIBLE: the real tag opens the sub-format GUID
                tag = struct.unpack("<H", body[24:26])[0]
        elif cid == b"data":
            samples = body
        pos += 8 + size + (size & 1)
    assert samples is not None, path
    if expect_float:
        assert tag == 3 and bits == 32, f"{path}: format tag {tag}, {bits} bits (want float32, the capture's own)"
        return np.frombuffer(samples, dtype="<f4").astype(np.float64)
    assert tag == 1 and bits == 24, f"{path}: format tag {tag}, {bits} bits"
    raw = np.frombuffer(samples, dtype=np.uint8).reshape(-1, 3)
    v = raw[:, 0].astype(np.int32) | (raw[:, 1].astype(np.int32) << 8) | (raw[:, 2].astype(np.int32) << 16)
    v = np.where(v >= 1 << 23, v - (1 << 24), v)
    return v.astype(np.float64) / (1 << 23)


def locate(samples, seed, around, reach=4000, window=2400):
    """The JACK sample whose signal the file starts with (exact match of `window` samples)."""
    head = samples[:window]
    best, best_err = None, 1e9
    lo = int(round(around)) - reach
    ref = jack_studio.mic(seed, lo, 2 * reach + window)
    for off in range(0, 2 * reach):
        err = np.max(np.abs(ref[off:off + window] - head))
        if err < best_err:
            best, best_err = lo + off, err
    return best, best_err


class Rig:
    def __init__(self, build, mics_ltc, rate="30"):
        self.build = build
        self.rate = rate
        self.mics_ltc = mics_ltc
        self.tmp = tempfile.mkdtemp(prefix="duet-ltc-take.")
        # One fixed name: jackd keeps a registry of servers, which names that come and go would fill.
        self.server = "duet_take_test"
        self.env = dict(os.environ, HOME=self.tmp, JACK_DEFAULT_SERVER=self.server,
                        JACK_NO_AUDIO_RESERVATION="1")
        os.environ.update(JACK_DEFAULT_SERVER=self.server, JACK_NO_AUDIO_RESERVATION="1")
        self.procs = []
        self.port = free_port()
        self.addr = "127.0.0.1:%d" % self.port
        ltc_in = " 2 duet_studio:ltc" if mics_ltc else ""  # the house LTC on a third input too
        with open(os.path.join(self.tmp, ".asoundrc"), "w") as f:
            f.write("""
pcm.duet_ltc { type jack capture_ports { 0 duet_studio:ltc } }
pcm.duet_mics_a { type jack capture_ports { 0 duet_studio:a_main 1 duet_studio:a_backup%s } }
pcm.duet_mics_b { type jack capture_ports { 0 duet_studio:b_main 1 duet_studio:b_backup%s } }
""" % (ltc_in, ltc_in))

    def start_jack(self):
        # jackd's log says when the dummy driver missed a cycle ("XRun"): it then re-anchors its
        # clock, so the sample clock steps against CLOCK_MONOTONIC (kept with DUET_KEEP).
        self.jack_log = open(os.path.join(self.tmp, "jackd.log"), "w")
        p = subprocess.Popen(["jackd", "-n", self.server, "-r", "-d", "dummy", "-r", str(RATE), "-p", "480"],
                             env=self.env, stdout=self.jack_log, stderr=subprocess.STDOUT)
        self.procs.append(p)
        for _ in range(100):
            if subprocess.run(["jack_lsp"], env=self.env, capture_output=True).returncode == 0:
                return
            time.sleep(0.05)
        raise RuntimeError("jackd did not start")

    def start_duetd(self):
        video_rate = "30" if self.rate == "30" else "29.97"
        config = {
            "root": os.path.join(self.tmp, "takes"),
            "fit_window_s": float(os.environ.get("DUET_FIT_WINDOW_S", "30")),
            "house": {"backend": "ltc", "rate": self.rate, "pcm": "duet_ltc", "channel": 0,
                      "sample_rate": RATE, "format": "FLOAT_LE"},
            "actors": [
                {"name": "A", "color_width": 512, "color_height": 32, "color_rate": video_rate,
                 "depth_width": 8, "depth_height": 8, "depth_rate": video_rate,
                 "mics": {"backend": "alsa", "pcm": "duet_mics_a", "format": "FLOAT_LE"}},
                {"name": "B", "color_width": 512, "color_height": 32, "color_rate": video_rate,
                 "depth_width": 8, "depth_height": 8, "depth_rate": video_rate,
                 "mics": {"backend": "alsa", "pcm": "duet_mics_b", "format": "FLOAT_LE"}},
            ],
        }
        if self.mics_ltc:
            for actor in config["actors"]:
                actor["mics"]["channels"] = {"main": 0, "backup": 1, "ltc": 2}
        if os.environ.get("DUET_DEVICE_LOG"):  # for timing analyses: uncompressed, easy to read
            config["device_log"] = {"enabled": True, "compression": "none"}
        path = os.path.join(self.tmp, "duetd.json")
        with open(path, "w") as f:
            json.dump(config, f)
        self.log = open(os.path.join(self.tmp, "duetd.log"), "w")
        p = subprocess.Popen([os.path.join(self.build, "daemon", "duetd"), "--config", path,
                              "--listen", self.addr, "--no-preview"],
                             env=self.env, stdout=self.log, stderr=subprocess.STDOUT)
        self.procs.append(p)

    def ctl(self, *args, check=True):
        r = subprocess.run([os.path.join(self.build, "daemon", "duetctl"), "--server", self.addr, "--json", *args],
                           env=self.env, capture_output=True, text=True, timeout=60)
        if check and r.returncode != 0:
            raise RuntimeError("duetctl %s: %s %s" % (" ".join(args), r.stdout, r.stderr))
        return r.stdout

    def wait_locked(self, timeout=20):
        deadline = time.time() + timeout
        while time.time() < deadline:
            r = subprocess.run([os.path.join(self.build, "daemon", "duetctl"), "--server", self.addr, "--json", "status"],
                               env=self.env, capture_output=True, text=True)
            if "LOCK_STATE_LOCKED" in r.stdout:
                return
            time.sleep(0.1)
        raise RuntimeError("no LTC lock; duetd log:\n" + open(self.log.name).read()[-3000:])

    def close(self):
        for p in reversed(self.procs):
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
        for f in (getattr(self, "log", None), getattr(self, "jack_log", None)):
            if f is not None:
                f.close()
        if getattr(self, "jack_log", None) is not None:
            xruns = open(self.jack_log.name, errors="replace").read().count("XRun")
            if xruns:
                print("note: jackd's dummy driver missed %d cycles (XRun in jackd.log): its clock re-anchored, "
                      "which moves a timestamp cut (keep the machine idle)" % xruns)
        if os.environ.get("DUET_KEEP"):
            print("kept", self.tmp)
        else:
            shutil.rmtree(self.tmp, ignore_errors=True)


def record(rig, slate, seconds):
    rig.ctl("take", "arm", "--slate", slate)
    rig.ctl("take", "start")
    take = json.loads(rig.ctl("take", "stop", "--after", str(seconds)))
    path = take["path"]
    with open(os.path.join(path, "take.json")) as f:
        return path, json.load(f)


def check_exact_take(studio, path, m, failures, mics_ltc):
    start, stop = m["start_frame"], m["stop_frame"]
    boundary = studio.ltc.boundary(start)
    print("take %s: start %s (frame %d), LTC boundary at JACK sample %.2f" % (m["id"], m["start_timecode"], start, boundary))
    # The start timecode is the LTC's label of that frame: 10:00:00:00 + frames since the LTC began.
    hh, mm, ss, ff = jack_studio.label(start)
    expected_label = "%02d:%02d:%02d%s%02d" % (hh, mm, ss, ";" if jack_studio.DROP_FRAME else ":", ff)
    if m["start_timecode"] != expected_label:
        failures.append("start timecode %s, the LTC said %s" % (m["start_timecode"], expected_label))
    if not (studio.first_frame <= start):
        failures.append("start frame %d is before the LTC's first frame %d" % (start, studio.first_frame))
    worst = 0
    offsets = []
    tolerance = MICS_LTC_TOLERANCE_SAMPLES if mics_ltc else TOLERANCE_SAMPLES
    want_cut = "ltc" if mics_ltc else "clock_fit"
    for st in m["streams"]:
        if st["kind"] != "audio":
            continue
        if (st.get("start_cut"), st.get("stop_cut")) != (want_cut, want_cut):
            failures.append("%s: cut by %s / %s, expected %s" % (st["name"], st.get("start_cut"), st.get("stop_cut"), want_cut))
        port = ("a_" if st["actor"] == "A" else "b_") + st["name"].split("/")[-1]
        samples = read_wav(os.path.join(path, st["file"]))
        found, err = locate(samples, jack_studio.MIC_SEEDS[port], boundary)
        off = found - round(boundary)
        worst = max(worst, abs(off))
        offsets.append(off)
        print("  %-12s first sample is JACK sample %d (match error %.1e): %+d samples from the sample under the boundary"
              % (st["name"], found, err, off))
        if err > 1e-4:
            failures.append("%s: its first samples match no window of the source" % st["name"])
        elif abs(off) > tolerance:
            failures.append("%s: first sample %+d samples from the start frame's boundary" % (st["name"], off))
    # At 29.97 a frame is 1601.6 samples: the export holds the samples from the start frame's
    # boundary to the stop frame's, so a length that is not whole is rounded one way or the other.
    exact = (stop - start) * RATE / jack_studio.FRAME_RATE
    expected = {int(np.floor(exact + 1e-9)), int(np.ceil(exact - 1e-9))}
    for e in m["exports"]:
        if e["kind"] == "audio" and e["count"] not in expected:
            failures.append("%s holds %d samples, expected %s" % (e["file"], e["count"], sorted(expected)))
        if e["kind"] == "audio":
            with wave.open(os.path.join(path, e["file"])) as w:
                if w.getnframes() not in expected:
                    failures.append("%s has %d frames on disk, expected %s" % (e["file"], w.getnframes(), sorted(expected)))
    print("  worst BWF start offset: %d samples" % worst)
    return offsets


def check_live_mic(studio, path, m, muted_at, failures):
    switches = [s for s in m.get("live_mic", []) if s["actor"] == "A"]
    # The house frame whose boundary is the last one at or before the first muted sample.
    expected = m["start_frame"] + int((muted_at - studio.ltc.boundary(m["start_frame"])) // studio.ltc.spf)
    print("take %s: A's main muted at JACK sample %d (house frame %d); live mic %s"
          % (m["id"], muted_at, expected, switches))
    if [s["mic"] for s in switches] != ["backup"]:
        failures.append("take 3: expected one switch to backup, got %s" % switches)
        return
    # The switch takes effect where the selector decided it: half a second (its persistence, 15
    # frames at 30 fps) into the silence, what the console showed as LIVE from then on.
    decided = expected + 15
    if abs(switches[0]["house_frame"] - decided) > 1:
        failures.append("take 3: switch at frame %d, main went silent in frame %d (the switch belongs at %d)"
                        % (switches[0]["house_frame"], expected, decided))
    if [s for s in m.get("live_mic", []) if s["actor"] == "B"]:
        failures.append("take 3: B's live mic switched")
    # export/A.wav follows the backup after the switch: not silent there.
    export = read_wav(os.path.join(path, "export", "A.wav"), expect_float=False)
    cut = switches[0]["at_sample"] + RATE // 10
    tail = export[cut:cut + RATE // 2]
    rms = float(np.sqrt(np.mean(tail ** 2))) if len(tail) else 0.0
    print("  export/A.wav after the switch: RMS %.4f (backup live)" % rms)
    if rms < 0.01:
        failures.append("take 3: export/A.wav is silent after the switch (RMS %.5f)" % rms)


def three_takes(rig, studio, mics_ltc):
    """A 4 s take checked exactly, one with the LTC pulled mid-take, one with A's main muted."""
    failures = []
    path, m = record(rig, "ltc", 4)
    if m["state"] != "complete":
        failures.append("take 1 %s: %s" % (m["state"], m.get("failure", "")))
    else:
        check_exact_take(studio, path, m, failures, mics_ltc)

    # LTC pulled mid-take for a second: the take completes on the free-running clock.
    rig.ctl("take", "arm", "--slate", "pulled")
    rig.ctl("take", "start")
    time.sleep(1.0)
    studio.ltc.muted = True
    time.sleep(1.2)
    studio.ltc.muted = False
    time.sleep(1.5)
    take = json.loads(rig.ctl("take", "stop"))
    with open(os.path.join(take["path"], "take.json")) as f:
        m2 = json.load(f)
    types = [e["type"] for e in m2.get("timecode_events", [])]
    print("take %s: %s, timecode events %s" % (m2["id"], m2["state"], types))
    if m2["state"] != "complete":
        failures.append("take 2 %s" % m2["state"])
    if "free_running" not in types or "locked" not in types:
        failures.append("take 2: expected free_running then locked events, got %s" % types)
    if not all(s.get("free_running") for s in m2["streams"]):
        failures.append("take 2: streams not flagged free_running")

    # A's main microphone muted mid-take: the live mic switches to backup at the right
    # timecode, and export/A.wav follows it.
    rig.ctl("take", "arm", "--slate", "muted")
    rig.ctl("take", "start")
    time.sleep(1.5)
    with studio.lock:
        studio.muted_mics.add("a_main")
    time.sleep(2.0)
    take = json.loads(rig.ctl("take", "stop"))
    with studio.lock:
        studio.muted_mics.clear()
        muted_at = studio.muted_from["a_main"]
    with open(os.path.join(take["path"], "take.json")) as f:
        m3 = json.load(f)
    check_live_mic(studio, take["path"], m3, muted_at, failures)
    return failures


def verify(rig, take_id, failures):
    r = subprocess.run([os.path.join(rig.build, "daemon", "duetctl"), "--server", rig.addr, "take", "verify", take_id],
                       env=rig.env, capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        failures.append("take %s does not verify: %s" % (take_id, (r.stdout + r.stderr).strip()[-600:]))


def takes_in_a_row(rig, studio, mics_ltc, count, seconds):
    """`count` takes of `seconds` one after the other: each verified and checked at its start."""
    failures, worst = [], 0
    for i in range(count):
        path, m = record(rig, "row", seconds)
        take_failures = []
        if m["state"] != "complete":
            take_failures.append("take %s %s: %s" % (m["id"], m["state"], m.get("failure", "")))
        else:
            offsets = check_exact_take(studio, path, m, take_failures, mics_ltc)
            worst = max([worst] + [abs(o) for o in offsets])
            verify(rig, m["id"], take_failures)
        failures += take_failures
        print("take %d of %d: %s" % (i + 1, count, "; ".join(take_failures) or "ok"))
    print("%d takes of %g s in a row: %d failed checks; worst BWF start offset %d samples"
          % (count, seconds, len(failures), worst))
    return failures


def main():
    build = sys.argv[1]
    mics_ltc = "--mics-ltc" in sys.argv[2:]
    count = int(sys.argv[sys.argv.index("--takes") + 1]) if "--takes" in sys.argv else 0
    seconds = float(sys.argv[sys.argv.index("--seconds") + 1]) if "--seconds" in sys.argv else 5.0
    rate = sys.argv[sys.argv.index("--rate") + 1] if "--rate" in sys.argv else "30"
    jack_studio.set_rate(rate)
    for tool in ("jackd", "jack_lsp"):
        if shutil.which(tool) is None:
            print("SKIP: %s not installed" % tool)
            return 77
    rig = Rig(build, mics_ltc, rate)
    failures = []
    if os.environ.get("DUET_KEEP"):
        os.environ["DUET_JACK_TRUTH"] = os.path.join(rig.tmp, "jack_truth.txt")
    try:
        rig.start_jack()
        studio = jack_studio.JackStudio(first_frame=jack_studio.frame_of(10, 0, 0, 0), ppm=50.0)
        studio.start()
        rig.start_duetd()
        rig.wait_locked()
        time.sleep(float(os.environ.get("DUET_FIT_SECONDS", "3")))  # clock-fit history
        if count:
            failures += takes_in_a_row(rig, studio, mics_ltc, count, seconds)
        else:
            failures += three_takes(rig, studio, mics_ltc)
        studio.close()
    finally:
        rig.close()
    for f in failures:
        print("FAIL:", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
