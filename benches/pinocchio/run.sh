#!/usr/bin/env bash
# Times Pinocchio's kernels on this machine beside rac's criterion benches (docs/perf.md,
# "Against the goal"). Installs Pinocchio 4.1.0 and Eigen from PyPI into a virtual environment
# under target/ (the C++ headers and libraries come with the wheels), compiles bench.cpp with
# -O3 -march=native (about 5 minutes on 2 cores), and runs it on ur5 and panda, the URDFs
# rac's benches use.
#
# Usage: benches/pinocchio/run.sh [RUNS]   (RUNS: how many times to time each robot; 3)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="$root/target/pinocchio"
venv="$out/venv"
runs="${1:-3}"

mkdir -p "$out"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check pin==4.1.0 cmeel-eigen==3.4.1
prefix="$(echo "$venv"/lib/python3*/site-packages/cmeel.prefix)"
if [ ! -d "$prefix/include/pinocchio" ] || [ ! -d "$prefix/include/eigen3" ]; then
  echo "Pinocchio or Eigen headers not found under $prefix" >&2
  exit 1
fi

bin="$out/bench"
if [ ! -x "$bin" ] || [ "$here/bench.cpp" -nt "$bin" ]; then
  echo "compiling $bin (g++ -O3 -march=native)" >&2
  # The definitions are those of the wheel's CMake targets, except
  # PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION: without it the algorithms compile here, for this
  # machine, instead of being taken from the wheel's library built for plain x86-64.
  g++ -std=c++17 -O3 -march=native -DNDEBUG -w \
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
    -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
    -I"$prefix/include" -I"$prefix/include/eigen3" \
    -c "$here/bench.cpp" -o "$out/bench.o"
  g++ "$out/bench.o" -o "$bin" -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lboost_serialization
fi

# Each URDF through Pinocchio's own parser (Python), saved as text for the bench to load.
urdf="$root/tests/reference/urdf"
"$venv/bin/python" "$here/save_models.py" "$urdf" "$out"
for i in $(seq "$runs"); do
  echo "# run $i of $runs: robot/op median_ns min_ns"
  "$bin" "$out/ur5.txt" tool0 ur5
  "$bin" "$out/panda.txt" panda_hand_tcp panda
done
