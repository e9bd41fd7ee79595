#!/usr/bin/env bash
# Fuzzes omnislam's readers of outside data with fuzz/ (omnislam-fuzz).
#
#   scripts/fuzz.sh list                         the targets
#   scripts/fuzz.sh TARGET SECONDS [ARGS...]     one target for SECONDS
#   scripts/fuzz.sh TARGET --execs N [ARGS...]   one target for N runs
#   scripts/fuzz.sh all SECONDS [ARGS...]        every target in turn
#   scripts/fuzz.sh smoke [SECONDS]              every target briefly (scripts/test.sh)
#   scripts/fuzz.sh replay TARGET FILE...        run inputs once
#
# ARGS go to omnislam-fuzz (--out DIR, --seed N). Failing inputs land in
# DIR/TARGET/{crash,slow,alloc}-* (default DIR: $TMPDIR/omnislam-fuzz);
# turn each into a regression by copying it to fuzz/regressions/TARGET/
# under a name that says what it broke, then fix the reader.
#
# Environment:
#   FUZZ_COVERAGE=1  build with SanitizerCoverage counters (scripts/sancov-rustc.sh)
#                    in target/fuzz-cov: coverage-guided, new inputs kept in
#                    DIR/TARGET/queue/. First build: several minutes.
#   FUZZ_NICE        niceness of the campaign (default 19: the machine is shared)
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"

target_dir=${CARGO_TARGET_DIR:-target}
if [ "${FUZZ_COVERAGE:-0}" = 1 ]; then
    export RUSTC_WRAPPER="$PWD/scripts/sancov-rustc.sh"
    target_dir=$PWD/target/fuzz-cov
fi
# The test profile (optimised, overflow checks and debug assertions on):
# shares its build with `cargo test`, and integer overflow is a crash.
CARGO_TARGET_DIR=$target_dir nice -n 10 cargo build -q --profile test -p omnislam-fuzz --bin omnislam-fuzz
bin=$target_dir/debug/omnislam-fuzz
nice_level=${FUZZ_NICE:-19}

case ${1:-} in
"" | -h | --help)
    sed -n '2,20p' "$0"
    exit 2
    ;;
list | replay)
    exec "$bin" "$@"
    ;;
smoke)
    exec nice -n "$nice_level" "$bin" smoke --seconds "${2:-2}" "${@:3}"
    ;;
all)
    secs=${2:?all SECONDS}
    status=0
    for t in $("$bin" list | awk '{print $1}'); do
        nice -n "$nice_level" "$bin" run "$t" --seconds "$secs" "${@:3}" || status=1
    done
    exit $status
    ;;
*)
    t=$1
    shift
    case ${1:-} in
    --execs) exec nice -n "$nice_level" "$bin" run "$t" "$@" ;;
    *) exec nice -n "$nice_level" "$bin" run "$t" --seconds "${1:?TARGET SECONDS}" "${@:2}" ;;
    esac
    ;;
esac
