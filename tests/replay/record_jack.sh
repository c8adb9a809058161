#!/usr/bin/env bash
# Records a checked-in replay log on jackd's dummy driver: house LTC and both actors' microphones
# through real alsa-lib (the ALSA jack plugin), written by tests/sim/jack_studio.py.
#   tests/replay/record_jack.sh OUT_DIR [jack_studio.py options, e.g. --ltc-off 5.5:0.8]
# DUET_MICS_LTC=1 also wires the LTC to a third input of each actor's microphone PCM (for a
# config with mics.channels.ltc).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${DUET_BUILD_DIR:-$root/build}
out=$1
shift
home=$(mktemp -d)
export HOME=$home JACK_DEFAULT_SERVER=duet_replay_record JACK_NO_AUDIO_RESERVATION=1
ltc_in=""
[ "${DUET_MICS_LTC:-0}" = 1 ] && ltc_in=" 2 duet_studio:ltc"
cat > "$home/.asoundrc" <<ASOUND
pcm.duet_ltc { type jack capture_ports { 0 duet_studio:ltc } }
pcm.duet_mics_a { type jack capture_ports { 0 duet_studio:a_main 1 duet_studio:a_backup$ltc_in } }
pcm.duet_mics_b { type jack capture_ports { 0 duet_studio:b_main 1 duet_studio:b_backup$ltc_in } }
ASOUND
jackd -n duet_replay_record -r -d dummy -r 48000 -p 480 > "$home/jackd.log" 2>&1 &
jack_pid=$!
trap 'kill $client_pid $jack_pid 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$home"' EXIT
for _ in $(seq 100); do jack_lsp > /dev/null 2>&1 && break; sleep 0.05; done
/usr/bin/python3 -W ignore "$root/tests/sim/jack_studio.py" --seconds 30 "$@" > "$home/client.log" 2>&1 &
client_pid=$!
for _ in $(seq 100); do jack_lsp 2>/dev/null | grep -q duet_studio:ltc && break; sleep 0.05; done
"$build/tests/duet_record_replay_log" --config "$out/config.json" --out "$out" --seconds "${DUET_TAKE_SECONDS:-2}"
