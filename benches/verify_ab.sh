#!/usr/bin/env bash
# Compares builds of `xtask` on `verify` round by round: wall and user seconds of each run,
# their medians and lowest per binary, and whether every binary wrote the same reports
# (docs/perf.md).
#
# The machine kind's speed drifts by tens of per cent within an hour and a copy of a binary
# can time apart from another copy of it, so the binaries run interleaved, each round from
# a fresh copy; a difference smaller than the spread of one binary's rounds is noise.
#
# Usage: benches/verify_ab.sh ROUNDS 'VERIFY ARGS' BINARY...
#   e.g. cargo build --profile test -p xtask; cp target/debug/xtask /tmp/xtask_before;
#   change the code, build again, and run
#   benches/verify_ab.sh 5 '--quick' /tmp/xtask_before target/debug/xtask
set -euo pipefail
if [ "$#" -lt 3 ]; then
  echo "usage: $0 ROUNDS 'VERIFY ARGS' BINARY..." >&2
  exit 2
fi
rounds="$1"
read -r -a verify_args <<<"$2"
shift 2
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
k=0
for bin in "$@"; do
  k=$((k + 1))
  names[k]="$k:$(basename "$bin")"
done
for r in $(seq "$rounds"); do
  k=0
  for bin in "$@"; do
    k=$((k + 1))
    cp "$bin" "$work/copy"
    rm -rf "$work/out$k"
    rc=0
    /usr/bin/time -f "${names[k]} %e %U" -o "$work/time" \
      "$work/copy" verify "${verify_args[@]}" --out "$work/out$k" >/dev/null 2>&1 || rc=$?
    grep -v "exited with" "$work/time" >>"$work/times.txt"
    if [ "$rc" -ne 0 ]; then
      echo "${names[k]}: verify exited with status $rc in round $r (a failed check or an error)" >&2
    fi
    rm -f "$work/copy"
  done
  echo "round $r of $rounds done" >&2
done
python3 - "$work/times.txt" <<'EOF'
import collections, statistics, sys

runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    f = line.split()
    if len(f) == 3:
        runs[f[0]].append((float(f[1]), float(f[2])))
print(f"{'binary':32} {'wall s, each round':40} {'median':>8} {'lowest':>8} {'user median':>12}")
for name, v in runs.items():
    wall = [w for w, _ in v]
    user = [u for _, u in v]
    rounds = " ".join(f"{w:.2f}" for w in wall)
    print(f"{name:32} {rounds:40} {statistics.median(wall):8.2f} {min(wall):8.2f} {statistics.median(user):12.2f}")
EOF
k=0
for bin in "$@"; do
  k=$((k + 1))
  if [ "$k" -gt 1 ]; then
    if diff -rq "$work/out1" "$work/out$k" >/dev/null; then
      echo "${names[k]}: reports byte-identical to ${names[1]}'s (last round)"
    else
      echo "${names[k]}: reports DIFFER from ${names[1]}'s (last round):"
      diff -rq "$work/out1" "$work/out$k" | head -20 || true
    fi
  fi
done
