#!/usr/bin/env bash
# The Debian package end to end: builds it with CPack, checks it with lintian, installs it with
# dpkg -i, checks the unit with systemd-analyze, runs the installed duetd with the installed
# config as the unit does (its ExecStart line, as user duet: there is no systemd in CI), records
# a take with the installed duetctl, waits for its preview from the installed generator module
# and model, then removes and purges the package and checks that nothing of it is left.
# Root only (CI runs as root); exit 77 (skipped) otherwise. Usage: package_test.sh BUILD_DIR
set -euo pipefail
build=$1
say() { printf 'package test: %s\n' "$*"; }
if [ "$(id -u)" -ne 0 ]; then say "not root: skipped (it installs a package)"; exit 77; fi
if dpkg-query -W -f='${Status}' duet 2>/dev/null | grep -q 'install ok installed'; then
  say "a duet package is installed on this machine already: skipped, not touching it"; exit 77
fi

work=$(mktemp -d /tmp/duet-package-XXXXXX)
daemon=""
cleanup() {
  [ -n "$daemon" ] && kill "$daemon" 2>/dev/null || true
  if dpkg-query -W -f='${Status}' duet 2>/dev/null | grep -q 'installed'; then dpkg -P duet >/dev/null 2>&1 || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

say "building the package"
(cd "$build" && cpack -G DEB -B "$work/pkg" -D CPACK_OUTPUT_FILE_PREFIX="$work/pkg" >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log"; exit 1; }
deb=$(ls "$work"/pkg/duet_*_*.deb)
say "built $(basename "$deb") ($(du -h "$deb" | cut -f1))"
dpkg-deb --info "$deb" | grep -E '^ (Package|Version|Architecture|Depends):'
if command -v lintian >/dev/null; then
  # Errors fail; warnings are printed (the package is not meant for the Debian archive).
  lintian --fail-on error --no-tag-display-limit "$deb" || { say "lintian found errors"; exit 1; }
else
  say "no lintian on this machine: not checked"
fi

dpkg -i "$deb" >"$work/dpkg.log" 2>&1 || { cat "$work/dpkg.log"; exit 1; }
for f in /usr/bin/duetd /usr/bin/duetctl /usr/bin/duet_gen /usr/lib/duet/libduet_generator_module.so \
         /usr/share/duet/models/default/body.pt /lib/systemd/system/duetd.service /lib/udev/rules.d/60-duet.rules \
         /etc/duet/duetd.json /usr/share/man/man1/duetd.1.gz /usr/share/man/man1/duetctl.1.gz /usr/share/man/man1/duet_gen.1.gz \
         /usr/share/bash-completion/completions/duetctl /usr/share/doc/duet/copyright; do
  [ -e "$f" ] || { say "missing after install: $f"; exit 1; }
done
getent passwd duet >/dev/null || { say "no duet user"; exit 1; }
for g in audio video plugdev; do id -nG duet | tr ' ' '\n' | grep -qx "$g" || { say "duet is not in $g"; exit 1; }; done
[ "$(stat -c %U /var/lib/duet/takes)" = duet ] || { say "/var/lib/duet/takes is not duet's"; exit 1; }
if command -v systemd-analyze >/dev/null; then
  systemd-analyze verify /lib/systemd/system/duetd.service
  say "systemd-analyze verify: clean"
fi
man -l /usr/share/man/man1/duetctl.1.gz >/dev/null 2>&1 || zcat /usr/share/man/man1/duetctl.1.gz | grep -q "token new"

# The unit's command line, as its user; only the port is this test's (a studio may run beside).
exec_line=$(sed -n 's/^ExecStart=//p' /lib/systemd/system/duetd.service)
port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
say "running: $exec_line --listen 127.0.0.1:$port (as duet)"
cd /
# setpriv execs duetd itself as duet (with its groups), so the signal below reaches duetd.
OPENBLAS_NUM_THREADS=1 setpriv --reuid=duet --regid=duet --init-groups -- $exec_line --listen "127.0.0.1:$port" \
  >"$work/duetd.log" 2>&1 &
daemon=$!
ctl() { /usr/bin/duetctl --server "127.0.0.1:$port" "$@"; }
for _ in $(seq 150); do
  ctl --json status 2>/dev/null | grep -q LOCK_STATE_LOCKED && break
  sleep 0.1
done
ctl --json status | grep -q LOCK_STATE_LOCKED || { cat "$work/duetd.log"; say "installed duetd did not lock"; exit 1; }
ctl take arm --slate package >/dev/null
ctl take start --lead-ms 300 >/dev/null
ctl take stop --after 2 >/dev/null
id=$(ctl --json takes | /usr/bin/python3 -c 'import json,sys; t=json.load(sys.stdin)["takes"]; print(t[-1]["id"])')
ctl take verify "$id"
timeout 600 /usr/bin/duetctl --server "127.0.0.1:$port" preview "$id" >"$work/preview.log" 2>&1 ||
  { cat "$work/preview.log" "$work/duetd.log"; say "no preview from the installed generator"; exit 1; }
dir=/var/lib/duet/takes/$id
[ "$(stat -c %U "$dir/take.json")" = duet ] || { say "the take is not duet's"; exit 1; }
[ -f "$dir/preview/generation.json" ] || { say "no preview in $dir"; exit 1; }
kill -TERM "$daemon"; wait "$daemon" || { cat "$work/duetd.log"; say "duetd did not exit cleanly"; exit 1; }
daemon=""
say "take $id recorded, verified and previewed by the installed duetd"
rm -rf "/var/lib/duet/takes/${id%%/*}"

dpkg -r duet >"$work/remove.log" 2>&1 || { cat "$work/remove.log"; exit 1; }
for f in /usr/bin/duetd /usr/bin/duetctl /usr/lib/duet /lib/systemd/system/duetd.service; do
  [ ! -e "$f" ] || { say "left after remove: $f"; exit 1; }
done
[ -f /etc/duet/duetd.json ] || { say "remove took the config (a conffile stays until purge)"; exit 1; }
dpkg -P duet >"$work/purge.log" 2>&1 || { cat "$work/purge.log"; exit 1; }
for f in /etc/duet /var/lib/duet; do [ ! -e "$f" ] || { say "left after purge: $f"; exit 1; }; done
! getent passwd duet >/dev/null || { say "the duet user outlived the purge"; exit 1; }
say "removed and purged cleanly"
