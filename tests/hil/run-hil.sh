#!/usr/bin/env bash
# Hardware-in-the-loop tests of the board layer (omnislam-board) against the
# Linux kernel's `vivid` virtual V4L2 driver, booted under qemu (TCG).
#
# On a fresh Debian 12 machine this:
#   1. installs qemu-system-x86, cpio and kmod with apt-get (when missing);
#   2. downloads Debian's linux-image-amd64 and busybox-static packages and
#      extracts (does not install) the kernel, vivid.ko and its dependencies,
#      caching them under target-hil/;
#   3. builds the static guest test binary (board/tests/hil.rs);
#   4. packs an initramfs, boots it under qemu, loads `vivid n_devs=4` and
#      runs the tests in the guest;
#   5. prints the guest's "N passed, M failed" line and exits non-zero when
#      a guest test failed or the guest did not report (boot failure/timeout).
#
# Environment: OMNISLAM_HIL_CACHE (cache folder, default <repo>/target-hil),
# OMNISLAM_HIL_TIMEOUT (seconds for the qemu run, default 150),
# OMNISLAM_HIL_FILTER (only run guest tests whose name contains it),
# CARGO_TARGET_DIR (default <repo>/target).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
CACHE=${OMNISLAM_HIL_CACHE:-$ROOT/target-hil}
TIMEOUT=${OMNISLAM_HIL_TIMEOUT:-150}
FILTER=${OMNISLAM_HIL_FILTER:-}
TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}
export DEBIAN_FRONTEND=noninteractive
START=$(date +%s)

log() { echo "[hil] $*" >&2; }
die() { echo "[hil] FAILED: $*" >&2; exit 1; }

# --- 1. host tools -----------------------------------------------------------
missing=()
command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
command -v cpio >/dev/null || missing+=(cpio)
command -v depmod >/dev/null || missing+=(kmod)
command -v gzip >/dev/null || missing+=(gzip)
if ((${#missing[@]})); then
    SUDO=; [ "$(id -u)" = 0 ] || SUDO=sudo
    log "installing ${missing[*]}"
    $SUDO apt-get update -q >/dev/null
    $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
fi
DEPMOD=$(command -v depmod || echo /sbin/depmod)

# --- 2. kernel, vivid and busybox, extracted from Debian packages ------------
mkdir -p "$CACHE/debs"
KPKG=$(apt-cache depends linux-image-amd64 2>/dev/null |
    awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
[ -n "$KPKG" ] || { apt-get update -q >/dev/null; KPKG=$(apt-cache depends linux-image-amd64 |
    awk '/Depends: linux-image-[0-9]/ {print $2; exit}'); }
[ -n "$KPKG" ] || die "cannot resolve the kernel package behind linux-image-amd64"
KVER=${KPKG#linux-image-}
KDIR="$CACHE/kernel-$KVER"
if [ ! -f "$KDIR/.done" ]; then
    log "fetching $KPKG and busybox-static (first run only)"
    rm -rf "$KDIR"; mkdir -p "$KDIR"
    (cd "$CACHE/debs" && { ls "${KPKG}"_*.deb >/dev/null 2>&1 || apt-get download -q -o APT::Sandbox::User=root "$KPKG" >/dev/null \
        || { apt-get update -q >/dev/null && apt-get download -q -o APT::Sandbox::User=root "$KPKG" >/dev/null; }; })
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
log "building the guest test binary"
HIL_BIN=$(cd "$ROOT" && CARGO_TARGET_DIR="$TARGET_DIR" RUSTFLAGS='-C target-feature=+crt-static' \
    cargo test -q -p omnislam-board --test hil --no-run --target x86_64-unknown-linux-gnu \
    --message-format=json 2>/dev/null |
    sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n1)
[ -x "$HIL_BIN" ] || die "building the guest test binary (rerun: cargo test -p omnislam-board --test hil --no-run --target x86_64-unknown-linux-gnu)"

# --- 4. initramfs -------------------------------------------------------------
IRD="$CACHE/initramfs"
rm -rf "$IRD"; mkdir -p "$IRD"/{bin,sbin,proc,sys,dev,tmp,etc}
cp "$KDIR/bin/busybox" "$IRD/bin/busybox"
for a in sh mount modprobe insmod poweroff echo cat ls sleep dmesg; do ln -s busybox "$IRD/bin/$a"; done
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
cp "$HIL_BIN" "$IRD/hil"
cat > "$IRD/init" <<INIT
#!/bin/sh
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
echo "HIL-BOOTED"
if modprobe vivid n_devs=4 node_types=0x101,0x101,0x101,0x101 \
        vid_cap_nr=0,1,2,3 vid_out_nr=4,5,6,7; then
    OMNISLAM_HIL=1 OMNISLAM_HIL_FILTER="$FILTER" RUST_BACKTRACE=1 /hil
    echo "HIL-EXIT-CODE=\$?"
else
    echo "HIL-EXIT-CODE=99 (modprobe vivid failed)"
fi
poweroff -f
INIT
chmod +x "$IRD/init"
(cd "$IRD" && find . | cpio -o -H newc --quiet | gzip -1) > "$CACHE/initramfs.cpio.gz"

# --- 5. boot ------------------------------------------------------------------
log "booting $(basename "$VMLINUZ") under qemu (TCG)"
CONSOLE="$CACHE/console.log"
set +e
timeout "$TIMEOUT" qemu-system-x86_64 -accel tcg -smp 2 -m 512 -nographic -nodefaults \
    -serial stdio -no-reboot -fw_cfg name=etc/sercon-port,string=0 \
    -kernel "$VMLINUZ" -initrd "$CACHE/initramfs.cpio.gz" \
    -append "console=ttyS0 panic=-1 edd=off quiet loglevel=3" </dev/null 2>&1 |
    tr -d '\r' | tee "$CONSOLE"
qrc=${PIPESTATUS[0]}
set -e
END=$(date +%s)
log "qemu finished (status $qrc) after $((END - START)) s in total"
[ "$qrc" = 124 ] && die "qemu timed out after ${TIMEOUT} s"
grep -q HIL-BOOTED "$CONSOLE" || die "the guest did not boot"
code=$(sed -n 's/^HIL-EXIT-CODE=\([0-9]*\).*/\1/p' "$CONSOLE" | tail -n1)
[ -n "$code" ] || die "the guest test binary did not finish"
summary=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$CONSOLE" | tail -n1 || true)
log "guest: ${summary:-no summary line}"
[ "$code" = 0 ] || die "guest tests exited with status $code"
[ -n "$summary" ] || die "no summary line from the guest"
log "ok"
