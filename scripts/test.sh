#!/usr/bin/env bash
# Runs every check of omnislam, installing what is missing first (Debian 12; see
# scripts/setup.sh; the HIL script installs qemu and fetches its kernel itself).
# Then: cargo fmt --check, clippy -D warnings, all tests (optimised test profile), the no_std
# builds of omnislam-core for two bare-metal targets, a fuzz smoke run of every reader
# (fuzz/, ~27 s), the Python tests of training/ (a venv in the cache, made once), and the HIL
# run under qemu.
# A test that ran nothing for want of a real sample or a Vulkan driver records itself in
# target/omnislam-skips.txt (host_sim/src/samples.rs); the skips are counted and listed at
# the end, whether the checks passed or not. Under CI=true a skip fails its test instead.
#
# Environment:
#   OMNISLAM_SAMPLES  folder with the real samples (default: ../shared/data beside the repo)
#   OMNISLAM_SKIP_HIL=1  skip the qemu hardware-in-the-loop run (it is part of CI)
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

# --- skips: cleared now, listed on exit ---------------------------------------
skips_dir="${CARGO_TARGET_DIR:-target}"
mkdir -p "$skips_dir"
export OMNISLAM_SKIPS_FILE="$(cd "$skips_dir" && pwd)/omnislam-skips.txt"
: >"$OMNISLAM_SKIPS_FILE"
list_skips() {
    local n
    n=$(grep -c '' "$OMNISLAM_SKIPS_FILE" 2>/dev/null || true)
    if [ "${n:-0}" -gt 0 ]; then
        printf '\n==> %s skipped (ran nothing; listed in %s)\n' "$n" "$OMNISLAM_SKIPS_FILE"
        sed 's/^/    /' "$OMNISLAM_SKIPS_FILE"
    fi
}
trap list_skips EXIT

# --- what the build and the tests need ----------------------------------------
scripts/setup.sh
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
bare_metal=(thumbv7em-none-eabihf aarch64-unknown-none)

# --- checks ------------------------------------------------------------------
step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets -- -D warnings

step "cargo test (workspace)"
cargo test --workspace

step "fuzz smoke: every reader of outside data, 2 s each (scripts/fuzz.sh for long runs)"
cargo run -q --profile test -p omnislam-fuzz --bin omnislam-fuzz -- smoke --seconds 2 \
    --out "${CARGO_TARGET_DIR:-target}/fuzz-smoke"

step "Python tests of training/ (parameter counts, the training step, the lookup tables)"
# The training venv (torch's CPU use pulls its CUDA wheels, ~5.6 GB) lives in a cache outside the
# clone and is created once from training/requirements.txt.
venv="${XDG_CACHE_HOME:-$HOME/.cache}/omnislam/venv-torch"
if [ ! -x "$venv/bin/python" ]; then
    mkdir -p "$(dirname "$venv")"
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q -r training/requirements.txt
fi
(cd training && OMP_NUM_THREADS=1 "$venv/bin/python" -m unittest discover -s tests)

for t in "${bare_metal[@]}"; do
    step "no_std build of omnislam-core for $t"
    cargo build -p omnislam-core --target "$t"
done

if [ "${OMNISLAM_SKIP_HIL:-0}" != 1 ] && [ -x tests/hil/run-hil.sh ]; then
    step "hardware in the loop: vivid under qemu"
    tests/hil/run-hil.sh
else
    echo "SKIPPED: hardware in the loop (OMNISLAM_SKIP_HIL=1 or no tests/hil/run-hil.sh)" >>"$OMNISLAM_SKIPS_FILE"
fi

step "all checks passed"
