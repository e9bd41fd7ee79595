#!/usr/bin/env bash
# RUSTC_WRAPPER for scripts/fuzz.sh --coverage: compiles the crates that
# read outside data (omnislam's own and the format crates under them) with
# SanitizerCoverage's inline 8-bit counters, everything else as usual.
# Stable rustc accepts these LLVM flags; the fuzz driver reads the counters
# (fuzz/src/coverage.rs).
rustc=$1
shift
instrument=0
prev=
for a in "$@"; do
    if [ "$prev" = --crate-name ]; then
        case $a in
        omnislam_sim | omnislam_board | omnislam_core | omnislam_fuzz | tiff | png | image | \
            serde_norway | unsafe_libyaml_norway | serde_json | fdeflate | weezl | miniz_oxide | flate2)
            instrument=1
            ;;
        esac
    fi
    prev=$a
done
if [ "$instrument" = 1 ]; then
    exec "$rustc" "$@" -C passes=sancov-module \
        -C llvm-args=-sanitizer-coverage-level=3 \
        -C llvm-args=-sanitizer-coverage-inline-8bit-counters
fi
exec "$rustc" "$@"
