#!/usr/bin/env bash
# Builds the release rgf-controller (and rgf-bench, rgf-testkit's benchmark) for the Jetson
# AGX Orin:
#
#   deploy/orin/build.sh                                       # ROS 2 Jazzy peers (default)
#   deploy/orin/build.sh --no-default-features --features humble   # Clearpath's Humble stack
#
# Extra arguments go to rgf-controller's `cargo build`. rgf-bench is built without
# rgf-testkit's feature `planner` (no planner for the robot's target) and with the
# controller's default features: it times the fabric step, which no feature changes. Needs
# (once):
#   apt-get install -y gcc-aarch64-linux-gnu libc6-dev-arm64-cross
#   rustup target add aarch64-unknown-linux-gnu
# The linker comes from .cargo/config.toml. Honours CARGO_TARGET_DIR; prints the path of
# the binary, i.e. ${CARGO_TARGET_DIR:-target}/aarch64-unknown-linux-gnu/release/rgf-controller.
set -euo pipefail
cd "$(dirname "$0")/../.."
TARGET=aarch64-unknown-linux-gnu
cargo build --release -p rgf-controller --target "$TARGET" --bin rgf-controller "$@"
cargo build --release -p rgf-testkit --no-default-features --target "$TARGET" --bin rgf-bench
dir="${CARGO_TARGET_DIR:-target}/$TARGET/release"
file "$dir/rgf-controller" 2>/dev/null || true
echo "$dir/rgf-controller"
