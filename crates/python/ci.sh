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
# The dev profile: the same settings as the test profile (Cargo.toml), so after `cargo test
# --workspace` only this crate and PyO3's glue compile (`cargo rustc --profile test` itself
# would build a test harness, not a loadable library). For timing the bindings against
# Pinocchio's (`bench.py`) build with `RAC_PYTHON_RELEASE=1` (or `pip install crates/python`).
profile=()
if [ "${RAC_PYTHON_RELEASE:-0}" = 1 ]; then profile=(--release); fi
VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" "$venv/bin/maturin" develop --quiet "${profile[@]}"
"$venv/bin/python" -m pytest -q tests
