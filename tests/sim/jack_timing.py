"""Where the read-time clock of the JACK rig goes wrong: a timing analysis of one kept run.

Run the real-time take test with its device logs kept and the studio client's cycle times recorded:
  DUET_KEEP=1 DUET_DEVICE_LOG=1 /usr/bin/python3 tests/sim/ltc_take_test.py build
then
  /usr/bin/python3 tests/sim/jack_timing.py KEPT_DIR [TAKE]   (TAKE: "row_018"; default the first)
It reads the first take's (or TAKE's) device logs (uncompressed MCAP: `device_log.compression` "none"), finds
which JACK frame every logged PCM read holds (by its content: every signal is a pure function of
the JACK frame), and prints for each PCM how its reads' timestamps sit against the studio
client's cycle callbacks (their lower envelope: a reference common to every PCM, minus the one
period each cycle delivers): minimum, percentiles, the minimum per second (what the fits rest
on). Then it replays the start cut from those reads the way duetd fits them (the house line,
with each LTC frame timed by its own period or by the earliest of the last 4 or 8, and each
microphone's line) and prints each actor's cut against the boundary, in samples.
"""

import glob
import json
import os
import struct
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import jack_studio  # noqa: E402

RATE = jack_studio.RATE
NS_PER_SAMPLE = 1e9 / RATE


def mcap_messages(path):
    """(topic, log_time, publish_time, data) of every message in an uncompressed MCAP."""
    with open(path, "rb") as f:
        buf = f.read()
    assert buf[:8] == b"\x89MCAP0\r\n", path
    channels, out = {}, []

    def records(b, pos, end):
        while pos + 9 <= end:
            op = b[pos]
            (n,) = struct.unpack_from("<Q", b, pos + 1)
            yield op, pos + 9, pos + 9 + n
            pos += 9 + n

    def handle(b, op, s, e):
        if op == 0x04:  # Channel: id u16, schema id u16, topic string, ...
            cid, _ = struct.unpack_from("<HH", b, s)
            (tl,) = struct.unpack_from("<I", b, s + 4)
            channels[cid] = b[s + 8:s + 8 + tl].decode()
        elif op == 0x05:  # Message: channel u16, sequence u32, log_time u64, publish_time u64, data
            cid, _seq, log_t, pub_t = struct.unpack_from("<HIQQ", b, s)
            out.append((channels.get(cid, "?"), log_t, pub_t, b[s + 22:e]))
        elif op == 0x06:  # Chunk: start, end, uncompressed size, crc, compression, records
            cl = struct.unpack_from("<I", b, s + 28)[0]
            comp = b[s + 32:s + 32 + cl].decode()
            if comp:
                raise SystemExit("%s: chunks are %s-compressed; record with DUET_DEVICE_LOG=1" % (path, comp))
            rs = s + 32 + cl + 8
            for op2, s2, e2 in records(b, rs, e):
                handle(b, op2, s2, e2)

    for op, s, e in records(buf, 8, len(buf)):
        handle(buf, op, s, e)
    return out


def protobuf_fields(data):
    """field number -> value (varints as int, length-delimited as bytes)."""
    fields, pos = {}, 0

    def varint(p):
        v, shift = 0, 0
        while True:
            c = data[p]
            v |= (c & 0x7F) << shift
            p += 1
            if c < 0x80:
                return v, p
            shift += 7

    while pos < len(data):
        key, pos = varint(pos)
        num, wire = key >> 3, key & 7
        if wire == 0:
            v, pos = varint(pos)
        elif wire == 2:
            n, pos = varint(pos)
            v, pos = data[pos:pos + n], pos + n
        elif wire == 1:
            v, pos = struct.unpack_from("<q", data, pos)[0], pos + 8
        elif wire == 5:
            v, pos = struct.unpack_from("<i", data, pos)[0], pos + 4
        else:
            raise ValueError("wire type %d" % wire)
        fields[num] = v
    return fields


def pcm_reads(path):
    reads = []
    for topic, log_t, _pub, data in mcap_messages(path):
        if topic != "/pcm":
            continue
        f = protobuf_fields(data)
        channels = f.get(4, 1)
        samples = np.frombuffer(f.get(15, b""), dtype="<f4").reshape(-1, channels)
        reads.append({"frames": f.get(5, 0), "ht_ns": f.get(6, 0), "ht_avail": f.get(7, 0),
                      "queued": f.get(8, 0), "counted_ns": f.get(9, 0), "log_ns": log_t, "samples": samples})
    return reads


def locate(signal_fn, head, around, reach):
    """The JACK frame where `head` starts, searched within +-reach of `around`."""
    lo = int(around) - reach
    ref = signal_fn(lo, 2 * reach + len(head))
    best, best_err = None, 1e9
    for off in range(2 * reach):
        err = float(np.max(np.abs(ref[off:off + len(head)] - head)))
        if err < best_err:
            best, best_err = lo + off, err
            if err == 0:
                break
    return best, best_err


def main():
    kept = sys.argv[1]
    truth = np.loadtxt(os.path.join(kept, "jack_truth.txt"), dtype=np.int64)
    t0s, entry_ns = truth[:, 0], truth[:, 1]
    # JACK frame -> monotonic ns: the lower envelope of the studio client's callback entries (the
    # earliest the graph ran for those frames), a least-squares slope lowered onto its minimum.
    x = t0s.astype(np.float64) - t0s[0]
    a = np.polyfit(x, entry_ns.astype(np.float64), 1)
    a[1] += float(np.min(entry_ns - np.polyval(a, x)))

    def jack_line(frame):
        return np.polyval(a, np.asarray(frame, dtype=np.float64) - t0s[0])

    lat_entry = (entry_ns - jack_line(t0s)) / 1000.0
    secs = ((entry_ns - entry_ns[0]) // 1e9).astype(int)
    print("JACK frames against CLOCK_MONOTONIC: %.1f ppm; the studio callback's entry after the envelope: "
          "median %.0f us, p99 %.0f us" % ((a[0] / NS_PER_SAMPLE - 1) * 1e6, np.median(lat_entry),
                                           np.percentile(lat_entry, 99)))
    print("  its lower envelope per second (us, the JACK clock's wander):",
          " ".join("%.0f" % lat_entry[secs == k].min() for k in range(secs.max() + 1) if (secs == k).any()))
    # The LTC source as the studio made it: frame k starts at origin + k * spf.
    # The run's house rate (its duetd.json) sets the labels the studio wrote from 10:00:00:00 on.
    with open(os.path.join(kept, "duetd.json")) as f:
        jack_studio.set_rate(json.load(f)["house"]["rate"])
    ltc = jack_studio.LtcSource(jack_studio.frame_of(10, 0, 0, 0), t0s[0] + 0.3 * RATE + 0.37, 50.0)

    takes = sorted(glob.glob(os.path.join(kept, "takes", "*", "*", "take.json")))
    if not takes:
        takes = sorted(glob.glob(os.path.join(kept, "takes", "**", "take.json"), recursive=True))
    if len(sys.argv) > 2:  # a take of the run other than its first: its name ("row_018")
        takes = [t for t in takes if os.path.basename(os.path.dirname(t)) == sys.argv[2]] or takes[:0]
        if not takes:
            sys.exit("no take %s in %s" % (sys.argv[2], kept))
    take_dir = os.path.dirname(takes[0])
    m = json.load(open(takes[0]))
    print("take %s: start frame %d" % (m["id"], m["start_frame"]))
    logs = sorted(glob.glob(os.path.join(take_dir, "devicelog", "**", "*.mcap"), recursive=True))
    streams = {}
    for log in logs:
        reads = pcm_reads(log)
        if not reads:
            continue
        name = os.path.relpath(log, os.path.join(take_dir, "devicelog"))
        is_ltc = "house" in name
        # Match a read that carries signal (the log's pre-roll can begin before the LTC does).
        fi = next(i for i, r in enumerate(reads) if np.count_nonzero(r["samples"][:, 0]) == r["frames"])
        first = reads[fi]
        guess_cycle = np.searchsorted(entry_ns, first["ht_ns"] or first["counted_ns"]) - 1
        around = t0s[max(guess_cycle, 0)]
        if is_ltc:
            fn = lambda s, n: ltc.render(s, n).astype(np.float64)  # noqa: E731
        else:
            seed = jack_studio.MIC_SEEDS[("a_" if name.startswith("A") else "b_") + "main"]
            fn = lambda s, n, seed=seed: jack_studio.mic(seed, s, n).astype(np.float64)  # noqa: E731
        # Three frames' worth (ten reads): LTC's bit pattern repeats within one read, so a single
        # read can match at more than one offset; the frames' labels make a longer window unique.
        head = np.concatenate([r["samples"][:, 0] for r in reads[fi:fi + 10]]).astype(np.float64)
        jack_at, err = locate(fn, head, around, 4800)
        jack_first = jack_at - sum(r["frames"] for r in reads[:fi])
        print("\n%s: %d reads, first read's samples are JACK frames from %d (match error %.1e)"
              % (name, len(reads), jack_first, err))
        # Each read's period-first-sample timestamp the way duetd computes it, against truth.
        ts_all = np.array(list(period_ts(reads)))
        pos, rows = jack_first, []
        for r, ts in zip(reads, ts_all):
            rows.append((pos, ts - jack_line(pos), r["queued"], r["ht_ns"] or r["counted_ns"]))
            pos += r["frames"]
        rows = np.array(rows)
        late = rows[:, 1] / 1000.0
        print("  timestamp - truth (us): min %.1f, p1 %.1f, median %.1f, p99 %.1f, max %.1f; queued>0 in %d reads"
              % (late.min(), np.percentile(late, 1), np.median(late), np.percentile(late, 99), late.max(),
                 int((rows[:, 2] > 0).sum())))
        secs = ((rows[:, 3] - rows[0, 3]) // 1e9).astype(int)
        per_s = [late[secs == s].min() for s in range(secs.max() + 1) if (secs == s).any()]
        print("  lower envelope per second (us):", " ".join("%.0f" % v for v in per_s))
        streams[name] = {"jack": rows[:, 0], "ts": ts_all, "ltc": is_ltc}
    replay_fits(streams, ltc, m, jack_line)


def period_ts(reads):
    for r in reads:
        if r["ht_ns"]:
            yield r["ht_ns"] - (r["ht_avail"] + r["frames"]) * NS_PER_SAMPLE
        else:
            yield r["counted_ns"] - (r["queued"] + r["frames"]) * NS_PER_SAMPLE


def lower_envelope(x, y):
    """duet's FitLine(kLowerEnvelope): the lower hull's edge spanning the mean x, as a function of x."""
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    hull = []
    for px, py in zip(x, y):
        while len(hull) >= 2:
            (ox, oy), (ax, ay) = hull[-2], hull[-1]
            if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) <= 0:
                hull.pop()
            else:
                break
        hull.append((px, py))
    mx = x.mean()
    i = 0
    while i + 2 < len(hull) and hull[i + 1][0] < mx:
        i += 1
    (ax, ay), (bx, by) = hull[i], hull[i + 1]
    slope = (by - ay) / (bx - ax)
    return lambda q: ay + slope * (np.asarray(q, dtype=np.float64) - ax)


def binned_floor(x, y, bins=32):
    """A candidate fit, not duetd's: the window cut into `bins` equal spans of x, the lowest point
    of each (against a provisional least-squares slope), and a line through those minima fitted
    as duet's kRobust fits (least squares, points beyond 3.5 robust sigmas dropped, twice). It
    averages the per-second wander of the floor where the hull rests on two points."""
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    lo, hi = x[0], x[-1]
    b = np.minimum(((x - lo) / (hi - lo) * bins).astype(int), bins - 1)
    r = y - np.polyval(np.polyfit(x - lo, y, 1), x - lo)
    idx = [int(np.argmin(np.where(b == k, r, np.inf))) for k in range(bins) if (b == k).any()]
    mx, my = x[idx], y[idx]
    c = np.polyfit(mx - lo, my, 1)
    for _ in range(2):
        res = my - np.polyval(c, mx - lo)
        keep = np.abs(res) <= max(3.5 * 1.4826 * np.median(np.abs(res)), 1.0)
        if keep.all() or keep.sum() < 2:
            break
        mx, my = mx[keep], my[keep]
        c = np.polyfit(mx - lo, my, 1)
    return lambda q: np.polyval(c, np.asarray(q, dtype=np.float64) - lo)


def replay_fits(streams, ltc, m, jack_line, window_s=30.0):
    """The start cut as duetd's fits would make it from these reads: the house line (LTC frame ->
    time, each frame timed by the period it was decoded in, or by the earliest of the last K
    periods) and each mic's line (sample -> time), over the points before the start frame."""
    S = m["start_frame"]
    b = ltc.boundary(S)
    ltc_s = next(v for v in streams.values() if v["ltc"])
    frames = np.arange(ltc.first_frame + 2, S + 15)
    bounds = np.array([ltc.boundary(k) for k in frames])
    # libltc hands a frame over in the period that holds its word's last bit.
    idx = np.searchsorted(ltc_s["jack"], bounds + ltc.spf, side="right") - 1
    ok = idx >= 8
    frames, bounds, idx = frames[ok], bounds[ok], idx[ok]
    t_start = jack_line(b)
    for fit_name, fit in (("lower envelope (duetd)", lower_envelope), ("binned floor (candidate)", binned_floor)):
        print("fit: %s" % fit_name)
        replay_cut(streams, ltc_s, frames, bounds, idx, S, b, t_start, window_s, fit)


def replay_cut(streams, ltc_s, frames, bounds, idx, S, b, t_start, window_s, fit):
    mics = {}
    for name, v in streams.items():
        if v["ltc"]:
            continue
        k = v["ts"] < t_start + 0.5e9  # the cut waits for half a second of audio past it
        n = int(window_s * 100)
        mics[name] = fit(v["jack"][k][-n:].astype(np.float64), v["ts"][k][-n:])
    for K in (1, 4, 8):
        per = np.array([min(ltc_s["ts"][i - j] + (bd - ltc_s["jack"][i - j]) * NS_PER_SAMPLE for j in range(K))
                        for i, bd in zip(idx, bounds)])
        keep = frames <= S + 10
        hx, hy = frames[keep][-int(2 * window_s * 30):], per[keep][-int(2 * window_s * 30):]
        t_cut = float(fit(hx.astype(np.float64), hy)(S))
        out = []
        for name, line in mics.items():
            lo, hi = b - 48000, b + 48000
            for _ in range(60):
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if line(mid) < t_cut else (lo, mid)
            out.append("%s %+.1f" % (name.split("/")[0], lo - b))
        print("  replayed cut, house frames timed by the earliest of %d period(s): %s samples" % (K, ", ".join(out)))


if __name__ == "__main__":
    main()
