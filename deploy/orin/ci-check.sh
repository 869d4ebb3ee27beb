#!/usr/bin/env bash
# CI check of the Orin (aarch64) build, called from .ci/run:
#   1. installs the cross toolchain and qemu (only what is missing);
#   2. builds the release rgf-controller + rgf-bench for aarch64-unknown-linux-gnu
#      (deploy/orin/build.sh) and prints the binary size;
#   3. smoke test under user-mode qemu: mock HAL, simulated time, a few seconds towards a
#      subgoal, ROS 2 off (--no-ros: qemu-user has no IP_MULTICAST_IF, so no DDS context);
#      checks final_ee_error_m < 0.01 and stop_reason == "duration" from its --json output;
#   4. times the fabric step under emulation (rgf-bench fabrics; informational);
#   5. runs rgf-controller's kinematics/fabrics/config unit and integration tests and
#      rgf-testkit's golden test compiled for aarch64 under the qemu runner of
#      .cargo/config.toml.
# Prints the time of each step. Fails on any failure. Honours CARGO_TARGET_DIR.
# Env: RGF_ORIN_SKIP_TESTS=1 skips step 5 (a quick local check).
set -euo pipefail
cd "$(dirname "$0")/../.."
TARGET=aarch64-unknown-linux-gnu
T0=$(date +%s)
step_start=$T0
timings=()
step() {
    local now
    now=$(date +%s)
    echo "== orin: $1"
    step_start=$now
}
done_step() {
    local now
    now=$(date +%s)
    timings+=("$(printf '%-28s %5d s' "$1" $((now - step_start)))")
    echo "-- orin: $1 took $((now - step_start)) s"
}

step "toolchain"
need_apt=()
command -v aarch64-linux-gnu-gcc >/dev/null || need_apt+=(gcc-aarch64-linux-gnu)
[ -e /usr/aarch64-linux-gnu/lib/libc.so.6 ] || need_apt+=(libc6-dev-arm64-cross)
command -v qemu-aarch64-static >/dev/null || need_apt+=(qemu-user-static)
if [ ${#need_apt[@]} -gt 0 ]; then
    echo "installing ${need_apt[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
        gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user-static >/dev/null
fi
rustup target add "$TARGET" 2>&1 | grep -v "is up to date" || true
rustup target list --installed | grep -qx "$TARGET"
aarch64-linux-gnu-gcc --version | head -1
qemu-aarch64-static --version | head -1
done_step "toolchain"

step "cross build (release, $TARGET)"
deploy/orin/build.sh
dir="${CARGO_TARGET_DIR:-target}/$TARGET/release"
bin="$dir/rgf-controller"
bench="$dir/rgf-bench"
done_step "cross build"
size=$(stat -c %s "$bin")
stripped=$(mktemp)
aarch64-linux-gnu-strip -o "$stripped" "$bin"
ssize=$(stat -c %s "$stripped")
rm -f "$stripped"
echo "aarch64 rgf-controller: $size bytes ($((size / 1024)) KiB; $((ssize / 1024)) KiB stripped)"

run() { deploy/orin/qemu-runner.sh "$@"; }

step "smoke test under qemu (mock HAL, --sim-time, --no-ros)"
run "$bin" check-config deploy/dinova/controller.toml
out=$(run "$bin" --config deploy/dinova/controller.toml --hal mock \
    --subgoal 1.0,0.4,0.6 --duration 6 --sim-time --json --no-ros)
echo "$out"
python3 - "$out" <<'PY'
import json, sys
r = json.loads(sys.argv[1].strip().splitlines()[-1])
err, stop = r.get("final_ee_error_m"), r.get("stop_reason")
print(f"final_ee_error_m = {err} m, stop_reason = {stop!r}, ticks = {r.get('ticks')}, "
      f"loop step p50/p99 = {r.get('step_us_p50')}/{r.get('step_us_p99')} us (emulated)")
ok = err is not None and err < 0.01 and stop == "duration" and "ros" not in r
sys.exit(0 if ok else "smoke test failed: need final_ee_error_m < 0.01 and stop_reason == 'duration' without ROS 2")
PY
done_step "smoke test"

step "fabric step time under qemu (informational)"
bout=$(run "$bench" fabrics --obstacles 10 --steps 5000 --json)
echo "$bout"
python3 - "$bout" <<'PY'
import json, sys
r = json.loads(sys.argv[1].strip().splitlines()[-1])
us = {k[len("step_ns_"):]: r[k] / 1000 for k in r if k.startswith("step_ns_")}
print("emulated fabric step (10 obstacles, %d spheres), us: " % r["spheres"]
      + ", ".join(f"{k} {v:.0f}" for k, v in us.items())
      + f"; allocations/step {r['allocs_per_step']}, errors {r['errors']}")
PY
done_step "fabric step bench"

if [ "${RGF_ORIN_SKIP_TESTS:-0}" != 1 ]; then
    step "rgf-controller and rgf-testkit tests for $TARGET under qemu"
    # Library unit tests (kinematics, fabrics, rt, config, the ROS 2 conversions: no DDS
    # context) and the integration tests on the robot model and check-config (its aarch64
    # binary started through qemu); then rgf-testkit's check against the golden fabrics
    # files (testdata/, found by absolute path), without its feature `planner` as
    # build.sh builds rgf-bench. The binaries have no unit tests: not built, to save their
    # LTO links.
    # RGF_ORIN_TEST_ARGS replaces the controller's selection, RGF_ORIN_TESTKIT_ARGS
    # rgf-testkit's.
    # shellcheck disable=SC2086
    RGF_EXE_RUNNER="qemu-aarch64-static -L /usr/aarch64-linux-gnu" \
        cargo test -p rgf-controller --target "$TARGET" --release \
        ${RGF_ORIN_TEST_ARGS:---lib --test kinematics --test model_errors --test no_alloc --test check_config}
    # shellcheck disable=SC2086
    cargo test -p rgf-testkit --no-default-features --target "$TARGET" --release \
        ${RGF_ORIN_TESTKIT_ARGS:---test golden}
    # The ROS 2 messages' CDR encoding and the drivers' ROS 2 halves (rgf-ros's unit tests,
    # no DDS context): byte order and alignment are what differ on the target.
    if [ -z "${RGF_ORIN_TEST_ARGS:-}" ]; then
        cargo test -p rgf-ros --target "$TARGET" --release --lib
    fi
    done_step "aarch64 tests"
fi

echo "== orin: summary"
printf '  %s\n' "${timings[@]}"
echo "  total (CI time added)        $(($(date +%s) - T0)) s"
echo "  aarch64 release rgf-controller: $size bytes, $ssize stripped"
