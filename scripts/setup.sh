#!/usr/bin/env bash
# Installs what building and testing omnislam needs on Debian 12, skipping what is present:
#   - a Rust toolchain (rustup) when `cargo` is missing;
#   - apt: glslc and spirv-tools (build.rs compiles and validates the compute shaders),
#     libvulkan1 and mesa-vulkan-drivers (lavapipe, the CPU Vulkan driver the GPU tests use);
#   - apt: chromium (the headless browser host_sim/tests/report_browser.rs and
#     scripts/check-report.sh open report.html in);
#   - rustup: rustfmt, clippy and the bare-metal targets the no_std core is built for.
# The HIL script (tests/hil/run-hil.sh) installs its own packages (qemu-system-x86, …).
set -euo pipefail

sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"

apt_install() {
    local missing=()
    for p in "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
    if ((${#missing[@]})); then
        echo "setup: installing ${missing[*]}" >&2
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
    fi
}

if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
    apt_install curl ca-certificates build-essential
    curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
    export PATH="$HOME/.cargo/bin:$PATH"
    echo "setup: installed Rust; open a new shell or run: . \"\$HOME/.cargo/env\"" >&2
fi

apt_install glslc spirv-tools libvulkan1 mesa-vulkan-drivers
apt_install chromium

installed_components=$(rustup component list --installed)
for c in rustfmt clippy; do
    grep -q "^$c" <<<"$installed_components" || rustup component add "$c"
done
installed_targets=$(rustup target list --installed)
for t in thumbv7em-none-eabihf aarch64-unknown-none; do
    grep -qx "$t" <<<"$installed_targets" || rustup target add "$t"
done
