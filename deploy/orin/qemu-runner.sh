#!/bin/sh
# Cargo runner for aarch64-unknown-linux-gnu (see .cargo/config.toml): on an x86_64 build
# machine it runs the binary under user-mode emulation,
#   qemu-aarch64-static -L /usr/aarch64-linux-gnu BINARY ARGS...
# (Debian `qemu-user-static`; the sysroot is Debian's `libc6-dev-arm64-cross`); on an
# aarch64 machine (the Orin itself) it runs the binary directly.
# User-mode qemu lacks IP_MULTICAST_IF, so no DDS context opens there: use `--no-ros`.
if [ "$(uname -m)" = aarch64 ]; then
    exec "$@"
fi
exec qemu-aarch64-static -L "${QEMU_LD_PREFIX:-/usr/aarch64-linux-gnu}" "$@"
