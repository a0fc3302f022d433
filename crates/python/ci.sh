#!/usr/bin/env bash
# Builds the `rac` Python package into a virtual environment under the build folder and runs
# its tests. Needs only python3 with venv and pip (PyPI reachable); everything else is
# installed into target/python-venv.
set -euo pipefail
cd "$(dirname "$0")"
root="$(cd ../.. && pwd)"
venv="$root/target/python-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check "maturin>=1.7,<2" "numpy>=1.21" "pytest>=7" "pandas>=1.5" "pyarrow>=12" "ray[tune]>=2.9"
# Release: the bindings are timed against Pinocchio's (`bench.py`). (Not the `test` profile:
# `cargo rustc --profile test` builds a test harness, not a loadable library.)
VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" "$venv/bin/maturin" develop --quiet --release
"$venv/bin/python" -m pytest -q tests
