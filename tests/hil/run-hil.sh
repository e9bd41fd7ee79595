#!/usr/bin/env bash
# Hardware-in-the-loop tests of the board layer (omnislam-board) against the
# Linux kernel's `vivid` virtual V4L2 driver, booted under qemu (TCG).
#
# On a fresh Debian 12 machine this:
#   1. installs qemu-system-x86, cpio and kmod with apt-get (when missing);
#   2. downloads Debian's linux-image-amd64 and busybox-static packages and
#      extracts (does not install) the kernel, vivid.ko and its dependencies,
#      caching them under target/hil/ (git-ignored);
#   3. builds the static guest test binary (board/tests/hil.rs) in its own
#      cargo target folder (target/hil/cargo), so that its RUSTFLAGS do not
#      invalidate the normal build;
#   4. packs an initramfs, boots it under qemu, loads `vivid n_devs=4` and
#      runs the tests in the guest;
#   5. prints the guest's "N passed, M failed" line and exits with the
#      guest's status: 0 when every guest test passed, the test binary's
#      status when one failed, 1 when the guest did not report (boot
#      failure, timeout, crash).
#
# Usage: tests/hil/run-hil.sh [--soak]   (needs root or sudo for apt-get on
# the first run, network for the two .deb files; ~120 MB of packages and
# kernel plus ~200 MB of cargo output under target/hil)
#
# --soak (or OMNISLAM_HIL_SOAK=1): the capture soak of issue 23 with 10 000
# frame sets (about 9 minutes under TCG) instead of the 60 of the default
# run; see docs/reliability.md.
#
# Environment: OMNISLAM_HIL_CACHE (cache folder, default <repo>/target/hil),
# OMNISLAM_HIL_TARGET_DIR (cargo target folder of the static build, default
# $OMNISLAM_HIL_CACHE/cargo), OMNISLAM_HIL_TIMEOUT (seconds for the qemu run,
# default 150), OMNISLAM_HIL_FILTER (only run guest tests whose name
# contains it), OMNISLAM_HIL_SMP (guest CPUs, default 2),
# OMNISLAM_HIL_CAPTURE=1 (also build the `omnislam` binary statically and
# run `omnislam capture` against the four vivid cameras in the guest; a
# much longer first build), OMNISLAM_HIL_SOAK_SETS (frame sets of the
# capture soak: default 60, 10 000 with --soak), OMNISLAM_HIL_SOAK_SEED
# (seed of its drop injection, decimal, default 24301 = 0x5eed).
set -euo pipefail

SOAK=${OMNISLAM_HIL_SOAK:-0}
for arg in "$@"; do
    case "$arg" in
        --soak) SOAK=1 ;;
        *) echo "usage: $0 [--soak]" >&2; exit 2 ;;
    esac
done
if [ "$SOAK" = 1 ]; then
    SOAK_SETS=${OMNISLAM_HIL_SOAK_SETS:-10000}
    # 10 000 sets at 20 Hz take ~520 s; the other tests, the boot and
    # TCG's stalls the rest.
    DEFAULT_TIMEOUT=1500
else
    SOAK_SETS=${OMNISLAM_HIL_SOAK_SETS:-60}
    DEFAULT_TIMEOUT=150
fi
SOAK_SEED=${OMNISLAM_HIL_SOAK_SEED:-24301}

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
CACHE=${OMNISLAM_HIL_CACHE:-$ROOT/target/hil}
TARGET_DIR=${OMNISLAM_HIL_TARGET_DIR:-$CACHE/cargo}
TIMEOUT=${OMNISLAM_HIL_TIMEOUT:-$DEFAULT_TIMEOUT}
FILTER=${OMNISLAM_HIL_FILTER:-}
SMP=${OMNISLAM_HIL_SMP:-2}
CAPTURE=${OMNISLAM_HIL_CAPTURE:-0}
export DEBIAN_FRONTEND=noninteractive
START=$(date +%s)

log() { echo "[hil] $(($(date +%s) - START)) s: $*" >&2; }
die() { echo "[hil] FAILED: $*" >&2; exit 1; }

# --- 1. host tools -----------------------------------------------------------
SUDO=; [ "$(id -u)" = 0 ] || SUDO=sudo
missing=()
command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
command -v cpio >/dev/null || missing+=(cpio)
command -v depmod >/dev/null || [ -x /sbin/depmod ] || missing+=(kmod)
command -v gzip >/dev/null || missing+=(gzip)
if ((${#missing[@]})); then
    log "installing ${missing[*]}"
    $SUDO apt-get update -q >/dev/null
    $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
fi
DEPMOD=$(command -v depmod || echo /sbin/depmod)

# --- 2. kernel, vivid and busybox, extracted from Debian packages ------------
mkdir -p "$CACHE/debs"
# The versioned kernel package behind the linux-image-amd64 meta package.
resolve_kpkg() {
    apt-cache depends linux-image-amd64 2>/dev/null |
        awk '/Depends: linux-image-[0-9]/ {print $2; exit}'
}
KPKG=$(resolve_kpkg)
if [ -z "$KPKG" ]; then
    $SUDO apt-get update -q >/dev/null || true
    KPKG=$(resolve_kpkg)
fi
if [ -z "$KPKG" ]; then
    # No package lists (offline?): fall back on a kernel extracted earlier.
    cached=$(ls -d "$CACHE"/kernel-*/.done 2>/dev/null | tail -n1 || true)
    [ -n "$cached" ] && KPKG=linux-image-$(basename "$(dirname "$cached")" | sed 's/^kernel-//')
fi
[ -n "$KPKG" ] || die "cannot resolve the kernel package behind linux-image-amd64"
KVER=${KPKG#linux-image-}
KDIR="$CACHE/kernel-$KVER"
if [ ! -f "$KDIR/.done" ]; then
    log "fetching $KPKG and busybox-static (first run only)"
    rm -rf "$KDIR"; mkdir -p "$KDIR"
    (cd "$CACHE/debs" && { ls "${KPKG}"_*.deb >/dev/null 2>&1 || apt-get download -q -o APT::Sandbox::User=root "$KPKG" >/dev/null \
        || { $SUDO apt-get update -q >/dev/null && apt-get download -q -o APT::Sandbox::User=root "$KPKG" >/dev/null; }; })
    (cd "$CACHE/debs" && { ls busybox-static_*.deb >/dev/null 2>&1 || apt-get download -q -o APT::Sandbox::User=root busybox-static >/dev/null; })
    dpkg-deb --fsys-tarfile "$CACHE/debs/${KPKG}"_*.deb |
        tar -x -C "$KDIR" --wildcards './boot/vmlinuz-*' "./lib/modules/$KVER/kernel/drivers/media/*" \
            "./lib/modules/$KVER/modules.order" "./lib/modules/$KVER/modules.builtin*"
    dpkg-deb --fsys-tarfile "$CACHE/debs"/busybox-static_*.deb | tar -x -C "$KDIR" ./bin/busybox
    "$DEPMOD" -b "$KDIR" "$KVER"
    touch "$KDIR/.done"
fi
VMLINUZ=$(ls "$KDIR"/boot/vmlinuz-* | head -n1)

# --- 3. static guest test binary ----------------------------------------------
log "building the guest test binary (cargo target folder $TARGET_DIR)"
command -v cargo >/dev/null || die "cargo not found (install Rust: https://rustup.rs)"
# The guest is x86_64 Linux: the host builds its binary natively.
[ "$(uname -m)" = x86_64 ] || die "the guest binary is built for x86_64-unknown-linux-gnu; this host is $(uname -m)"
BUILD_LOG="$CACHE/build.log"
HIL_BIN=$(cd "$ROOT" && CARGO_TARGET_DIR="$TARGET_DIR" RUSTFLAGS='-C target-feature=+crt-static' \
    cargo test -p omnislam-board --test hil --no-run --target x86_64-unknown-linux-gnu \
    --message-format=json 2>"$BUILD_LOG" |
    sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n1 || true)
if [ ! -x "$HIL_BIN" ]; then
    tail -n 30 "$BUILD_LOG" >&2
    die "building the guest test binary (log: $BUILD_LOG)"
fi
check_static() {
    if command -v readelf >/dev/null && readelf -l "$1" | grep -q 'program interpreter'; then
        die "$1 is not static (it has an ELF interpreter)"
    fi
}
check_static "$HIL_BIN"
CLI_BIN=
if [ "$CAPTURE" = 1 ]; then
    log "building the static omnislam binary (OMNISLAM_HIL_CAPTURE=1)"
    (cd "$ROOT" && CARGO_TARGET_DIR="$TARGET_DIR" RUSTFLAGS='-C target-feature=+crt-static' \
        cargo build -p omnislam-sim --bin omnislam --target x86_64-unknown-linux-gnu \
        2>>"$BUILD_LOG") || { tail -n 30 "$BUILD_LOG" >&2; die "building omnislam (log: $BUILD_LOG)"; }
    CLI_BIN="$TARGET_DIR/x86_64-unknown-linux-gnu/debug/omnislam"
    check_static "$CLI_BIN"
fi

# --- 4. initramfs -------------------------------------------------------------
# Per-run folder (concurrent runs sharing a cache do not clobber each other).
RUN="$CACHE/run.$$"
IRD="$RUN/initramfs"
trap 'rm -rf "$RUN"' EXIT
rm -rf "$RUN"; mkdir -p "$IRD"/{bin,sbin,proc,sys,dev,tmp,etc}
cp "$KDIR/bin/busybox" "$IRD/bin/busybox"
for a in sh mount modprobe insmod poweroff echo cat ls sleep dmesg grep wc; do ln -s busybox "$IRD/bin/$a"; done
# vivid and the modules it depends on (closure from modules.dep).
MODS="$KDIR/lib/modules/$KVER"
mkdir -p "$IRD/lib/modules/$KVER"
need=$(awk -F: -v want="vivid.ko" '
    { deps[$1] = $2 }
    END {
        for (k in deps) if (k ~ ("/" want "$")) start = k
        queue[start] = 1; n = 1; order[1] = start
        for (i = 1; i <= n; i++) {
            split(deps[order[i]], d, " ")
            for (j in d) if (!(d[j] in queue)) { queue[d[j]] = 1; order[++n] = d[j] }
        }
        for (i = 1; i <= n; i++) print order[i]
    }' "$MODS/modules.dep")
[ -n "$need" ] || die "vivid.ko not found in $KPKG"
for m in $need; do
    mkdir -p "$IRD/lib/modules/$KVER/$(dirname "$m")"
    cp "$MODS/$m" "$IRD/lib/modules/$KVER/$m"
done
cp "$MODS"/modules.order "$MODS"/modules.builtin* "$IRD/lib/modules/$KVER/"
"$DEPMOD" -b "$IRD" "$KVER"
# Debug info off (symbols stay for backtraces): a smaller initramfs boots faster.
install_bin() { if command -v strip >/dev/null; then strip --strip-debug -o "$2" "$1"; else cp "$1" "$2"; fi; }
install_bin "$HIL_BIN" "$IRD/hil"
cat > "$IRD/init" <<INIT
#!/bin/sh
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
echo "HIL-BOOTED"
if modprobe vivid n_devs=4 node_types=0x101,0x101,0x101,0x101 \
        vid_cap_nr=0,1,2,3 vid_out_nr=4,5,6,7; then
    OMNISLAM_HIL=1 OMNISLAM_HIL_FILTER="$FILTER" OMNISLAM_HIL_SOAK_SETS="$SOAK_SETS" \
        OMNISLAM_HIL_SOAK_SEED="$SOAK_SEED" RUST_BACKTRACE=1 RUST_LOG_STYLE=never /hil
    echo "HIL-EXIT-CODE=\$?"
    if [ -x /omnislam ]; then
        # The capture CLI end to end: 10 sets matched by timestamp (vivid
        # has no trigger input: its cameras run free), at whatever size the
        # vivid inputs give (not the rig's); then read the config back.
        RUST_LOG_STYLE=never /omnislam capture --devices /dev/video0,/dev/video1,/dev/video2,/dev/video3 \
            --out /tmp/capture --frames 10 --trigger free --any-size
        rc=\$?
        [ \$rc != 0 ] || /omnislam calib --config /tmp/capture/config.yaml >/dev/null || rc=98
        n=\$(ls /tmp/capture/cam1 /tmp/capture/cam2 /tmp/capture/cam3 /tmp/capture/cam4 2>/dev/null | grep -c png)
        lines=\$(cat /tmp/capture/capture.csv 2>/dev/null | wc -l)
        ls /tmp/capture
        if [ \$rc = 0 ] && [ \$n = 40 ] && [ \$lines = 11 ] && [ -f /tmp/capture/config.yaml ] && [ -f /tmp/capture/mask4.png ]; then
            echo "HIL-CAPTURE=ok (\$n images)"
        else
            echo "HIL-CAPTURE=FAILED (status \$rc, \$n images, \$lines csv lines)"
        fi
    fi
else
    echo "HIL-EXIT-CODE=99 (modprobe vivid failed)"
fi
poweroff -f
INIT
chmod +x "$IRD/init"
[ -z "$CLI_BIN" ] || install_bin "$CLI_BIN" "$IRD/omnislam"
(cd "$IRD" && find . | cpio -o -H newc --quiet | gzip -1) > "$RUN/initramfs.cpio.gz"

# --- 5. boot ------------------------------------------------------------------
log "booting $(basename "$VMLINUZ") under qemu (TCG)"
CONSOLE="$RUN/console.log"
set +e
timeout "$TIMEOUT" qemu-system-x86_64 -accel tcg -smp "$SMP" -m 512 -nographic -nodefaults \
    -serial stdio -no-reboot -fw_cfg name=etc/sercon-port,string=0 \
    -kernel "$VMLINUZ" -initrd "$RUN/initramfs.cpio.gz" \
    -append "console=ttyS0 panic=-1 edd=off quiet loglevel=3" </dev/null 2>&1 |
    tr -d '\r' | grep --line-buffered -v 'fw_cfg item names should be prefixed' | tee "$CONSOLE"
qrc=${PIPESTATUS[0]}
set -e
cp "$CONSOLE" "$CACHE/console.log" # the last run's console, kept
END=$(date +%s)
log "qemu finished (status $qrc); $((END - START)) s in total"
[ "$qrc" = 124 ] && die "qemu timed out after ${TIMEOUT} s"
grep -q HIL-BOOTED "$CONSOLE" || die "the guest did not boot"
code=$(sed -n 's/^HIL-EXIT-CODE=\([0-9]*\).*/\1/p' "$CONSOLE" | tail -n1)
[ -n "$code" ] || die "the guest test binary did not finish"
summary=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$CONSOLE" | tail -n1 || true)
log "guest: ${summary:-no summary line}"
if [ "$CAPTURE" = 1 ]; then
    cap=$(sed -n 's/^HIL-CAPTURE=//p' "$CONSOLE" | tail -n1)
    log "guest: omnislam capture: ${cap:-no report}"
    case "$cap" in ok*) ;; *) [ "$code" != 0 ] || code=1 ;; esac
fi
if [ "$code" != 0 ]; then echo "[hil] FAILED: guest tests exited with status $code" >&2; exit "$code"; fi
[ -n "$summary" ] || die "no summary line from the guest"
log "ok"
