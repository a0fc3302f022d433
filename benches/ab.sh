#!/usr/bin/env bash
# Compares criterion bench binaries (two builds of one bench, or more) round by round, and
# prints each bench's lowest and median point estimate per binary (docs/perf.md).
#
# Every round runs a fresh copy of every binary: on this machine kind two identical copies of
# one binary have timed 20 % apart (the rv4f nominal control tick 1.109 µs against 0.922 µs,
# 2026-12-24), and a copy that was fast in its first runs stayed slow after them, so a
# comparison of one copy of A with one copy of B can measure where the files landed rather
# than the code (docs/perf.md).
#
# Usage: benches/ab.sh ROUNDS FILTER BINARY...
#   e.g. cargo bench -p rac-benches --bench control --no-run, copy the executable it names
#   aside, change the code, build again, and run
#   benches/ab.sh 6 'rv4f/control_tick/' /tmp/control_before target/release/deps/control-<hash>
set -euo pipefail
if [ "$#" -lt 3 ]; then
  echo "usage: $0 ROUNDS FILTER BINARY..." >&2
  exit 2
fi
rounds="$1"
filter="$2"
shift 2
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for r in $(seq "$rounds"); do
  for bin in "$@"; do
    cp "$bin" "$work/copy"
    "$work/copy" --bench "$filter" --warm-up-time 0.5 --measurement-time 1.5 --noplot 2>/dev/null |
      sed "s|^|$(basename "$bin") |" >>"$work/out.txt"
    rm -f "$work/copy"
  done
  echo "round $r of $rounds done" >&2
done
python3 - "$work/out.txt" <<'EOF'
import collections, re, statistics, sys

unit = {"ps": 1e-3, "ns": 1.0, "µs": 1e3, "ms": 1e6, "s": 1e9}
times = collections.defaultdict(list)
name = None
for line in open(sys.argv[1]):
    binary, _, rest = line.strip().partition(" ")
    rest = rest.strip()
    m = re.match(r"^([A-Za-z0-9_]+/\S+)", rest)
    if m:
        name = m.group(1)
    t = re.search(r"time:\s+\[\S+ \S+ (\S+) (\S+)", rest)
    if t and name:
        times[(name, binary)].append(float(t.group(1)) * unit[t.group(2)])
        name = None
print(f"{'bench':56} {'binary':24} {'lowest ns':>12} {'median ns':>12} rounds")
for (bench, binary), v in sorted(times.items()):
    print(f"{bench:56} {binary:24} {min(v):12.4g} {statistics.median(v):12.4g} {len(v)}")
EOF
