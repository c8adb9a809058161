"""A studio's audio on jackd's dummy driver: one JACK client that writes house LTC and both
actors' main and backup microphones sample-synchronously, each a pure function of the absolute
JACK frame, so a test knows which speech sample sits under every LTC frame boundary.

Used by ltc_take_test.py (imported) and runnable alone for wiring checks:
  /usr/bin/python3 tests/sim/jack_studio.py --seconds 10
Needs Debian's python3-jack-client and python3-numpy (run with /usr/bin/python3).
"""

import argparse
import os
import threading
import time

import numpy as np

RATE = 48000
HOUSE_FPS = 30  # the labels' frames a second (30 for 29.97 too)
FRAME_RATE = 30.0  # frames a real second: 30, or 30000/1001 for 29.97
DROP_FRAME = False  # 29.97 drop-frame labels (set_rate("29.97df"))
FRAMES_PER_DAY = 24 * 3600 * 30


def set_rate(spec):
    """The house rate, "30" (the default), "29.97ndf" or "29.97df"; before a LtcSource is made."""
    global FRAME_RATE, DROP_FRAME, FRAMES_PER_DAY
    if spec not in ("30", "29.97ndf", "29.97df"):
        raise ValueError("rate %r: 30, 29.97ndf or 29.97df" % spec)
    FRAME_RATE = 30.0 if spec == "30" else 30000 / 1001
    DROP_FRAME = spec == "29.97df"
    FRAMES_PER_DAY = 24 * 6 * 17982 if DROP_FRAME else 24 * 3600 * 30


def label(frame):
    """(hh, mm, ss, ff) labelling house frame `frame` (frames since midnight)."""
    f = frame % FRAMES_PER_DAY
    if DROP_FRAME:
        # Frames 0 and 1 of every minute but each tenth are skipped in the labels.
        tens, rest = divmod(f, 17982)
        f += 18 * tens + (2 * ((rest - 2) // 1798) if rest >= 2 else 0)
    ff, s = f % HOUSE_FPS, f // HOUSE_FPS
    return s // 3600, (s // 60) % 60, s % 60, ff


def frame_of(hh, mm, ss, ff):
    """The house frame labelled hh:mm:ss:ff (the inverse of label())."""
    minutes = 60 * hh + mm
    f = (3600 * hh + 60 * mm + ss) * HOUSE_FPS + ff
    if DROP_FRAME:
        f -= 2 * (minutes - minutes // 10)
    return f


def ltc_bits(frame):
    """The 80 bits of the SMPTE 12M word labelling house frame `frame`."""
    hh, mm, ss, ff = label(frame)
    bits = np.zeros(80, dtype=np.int8)

    def put(at, width, value):
        for b in range(width):
            bits[at + b] = (value >> b) & 1

    put(0, 4, ff % 10)
    put(8, 2, ff // 10)
    put(16, 4, ss % 10)
    put(24, 3, ss // 10)
    put(32, 4, mm % 10)
    put(40, 3, mm // 10)
    put(48, 4, hh % 10)
    put(56, 2, hh // 10)
    bits[10] = int(DROP_FRAME)
    bits[64:80] = [0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 1]
    bits[27] = int(bits.sum()) % 2  # polarity correction: every frame starts on the same level
    return bits


class LtcSource:
    """LTC whose frame k (label first_frame + k) begins at JACK sample origin + k * spf, real-valued.

    `ppm` runs the generator's clock off the interface's. While `muted`, it writes silence.
    """

    def __init__(self, first_frame, origin, ppm=50.0, level=0.5):
        self.first_frame = first_frame
        self.origin = float(origin)
        self.spf = RATE / FRAME_RATE / (1 + ppm * 1e-6)
        self.level = level
        self.muted = False
        self._cache = {}

    def boundary(self, house_frame):
        """The real-valued JACK sample where house frame `house_frame` begins."""
        return self.origin + (house_frame - self.first_frame) * self.spf

    def _frame_bits(self, k):
        if k not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            b = ltc_bits(self.first_frame + k)
            # Transitions before each half-bit: one at every bit start, one more mid-bit for ones.
            starts = np.arange(80)
            ones_before = np.concatenate(([0], np.cumsum(b)[:-1]))
            self._cache[k] = (b, starts + ones_before)
        return self._cache[k]

    def render(self, first_sample, n):
        if self.muted:
            return np.zeros(n, dtype=np.float32)
        s = np.arange(first_sample, first_sample + n, dtype=np.float64)
        rel = s - self.origin
        k = np.floor(rel / self.spf).astype(np.int64)
        out = np.zeros(n, dtype=np.float32)
        bit_len = self.spf / 80
        for kk in np.unique(k):
            sel = k == kk
            if kk < 0:
                continue
            bits, transitions_before = self._frame_bits(int(kk))
            pos = rel[sel] - kk * self.spf
            b = np.minimum((pos // bit_len).astype(np.int64), 79)
            mid = (pos - b * bit_len) >= bit_len / 2
            count = transitions_before[b] + 1 + (mid & (bits[b] == 1))
            out[sel] = np.where(count % 2 == 1, self.level, -self.level)
        return out


def noise(seed, s):
    """Uniform noise in [-1, 1) keyed by (seed, sample index): reproducible at any offset."""
    x = s.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15) + np.uint64((seed * 0xBF58476D1CE4E5B9 + 1) % (1 << 64))
    x ^= x >> np.uint64(31)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(29)
    return (x >> np.uint64(11)).astype(np.float64) / float(1 << 53) * 2 - 1


def mic(seed, first_sample, n):
    """A speech-like test signal: noise and a voiced tone under a syllable envelope, a pure
    function of the absolute sample index (so any window of it identifies its position). An
    actor's main and backup microphones hear the same voice, so they share its syllables and
    pauses (VOICE_PHASE); their tones and noise differ."""
    s = np.arange(first_sample, first_sample + n, dtype=np.int64)
    t = s / RATE
    envelope = 0.5 + 0.5 * np.sin(2 * np.pi * 4.0 * t + VOICE_PHASE[seed])
    voiced = np.sin(2 * np.pi * (120 + 40 * seed) * t)
    return (0.25 * envelope * (0.6 * voiced + 0.4 * noise(seed, s))).astype(np.float32)


# Microphone signals by port: seeds distinguish every channel.
MIC_SEEDS = {"a_main": 1, "a_backup": 2, "b_main": 3, "b_backup": 4}
# The syllable envelope's phase by seed: one per actor. (With a phase per microphone, A's main
# sat in a pause of its own four times a second while the backup spoke, which the live-mic
# selector rightly calls main-silent: the switch then began up to a few frames before the mute.)
VOICE_PHASE = {1: 1.0, 2: 1.0, 3: 3.0, 4: 3.0}


class JackStudio:
    """The JACK client. Ports duet_studio:ltc, :a_main, :a_backup, :b_main, :b_backup."""

    def __init__(self, first_frame, ppm=50.0, name="duet_studio"):
        import jack  # python3-jack-client
        self.client = jack.Client(name, no_start_server=True)
        self.ports = {p: self.client.outports.register(p) for p in ["ltc"] + list(MIC_SEEDS)}
        self.ltc = None
        self.first_frame = first_frame
        self.ppm = ppm
        self.muted_mics = set()
        self.ltc_muted = False  # LTC lost: the ltc port writes silence meanwhile
        self.muted_from = {}  # port -> the first JACK sample written silent
        self.lock = threading.Lock()
        # DUET_JACK_TRUTH=FILE: one line per cycle (its first frame, CLOCK_MONOTONIC ns at the
        # callback's entry and exit), for timing analyses (jack_timing.py).
        self.truth_path = os.environ.get("DUET_JACK_TRUTH")
        self.truth = []
        self.client.set_process_callback(self._process)

    def _process(self, frames):
        entry = time.monotonic_ns() if self.truth_path else 0
        t0 = self.client.last_frame_time
        try:
            self._render(t0, frames)
        finally:
            if self.truth_path:
                self.truth.append((t0, entry, time.monotonic_ns()))

    def _render(self, t0, frames):
        with self.lock:
            if self.ltc is None:
                # LTC starts 0.3 s after the first cycle, on a fractional sample.
                self.ltc = LtcSource(self.first_frame, t0 + 0.3 * RATE + 0.37, self.ppm)
            self.ports["ltc"].get_array()[:] = 0 if self.ltc_muted else self.ltc.render(t0, frames)
            for p, seed in MIC_SEEDS.items():
                if p in self.muted_mics:
                    self.muted_from.setdefault(p, t0)
                    self.ports[p].get_array()[:] = 0
                else:
                    self.ports[p].get_array()[:] = mic(seed, t0, frames)

    def start(self):
        self.client.activate()

    def close(self):
        self.client.deactivate()
        self.client.close()
        if self.truth_path:
            with open(self.truth_path, "w") as f:
                for row in self.truth:
                    f.write("%d %d %d\n" % row)


class JackLoop:
    """A cable: duet_loop:in is copied to duet_loop:out in the same cycle (LTC output -> input)."""

    def __init__(self, name="duet_loop"):
        import jack  # python3-jack-client
        self.client = jack.Client(name, no_start_server=True)
        self.inp = self.client.inports.register("in")
        self.out = self.client.outports.register("out")
        self.client.set_process_callback(self._process)

    def _process(self, frames):
        self.out.get_array()[:] = self.inp.get_array()

    def start(self):
        self.client.activate()

    def close(self):
        self.client.deactivate()
        self.client.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10)
    ap.add_argument("--first-frame", type=int, default=10 * 3600 * HOUSE_FPS)
    ap.add_argument("--loop", action="store_true", help="be a loop cable instead of the studio")
    ap.add_argument("--ltc-off", help="FROM_S:FOR_S: LTC silent for FOR_S seconds from FROM_S after the start")
    a = ap.parse_args()
    client = JackLoop() if a.loop else JackStudio(a.first_frame)
    client.start()
    if a.ltc_off and not a.loop:
        off_from, off_for = (float(x) for x in a.ltc_off.split(":"))
        time.sleep(off_from)
        client.ltc_muted = True
        time.sleep(off_for)
        client.ltc_muted = False
        time.sleep(max(0.0, a.seconds - off_from - off_for))
    else:
        time.sleep(a.seconds)
    client.close()


if __name__ == "__main__":
    main()
