#!/usr/bin/env bash
# Installs rgf-controller on the Orin (run as root on the Orin, from a copy of this
# repository's deploy/ folder):
#
#   sudo deploy/orin/install.sh [BINARY]     # BINARY: the aarch64 rgf-controller
#                                            # (default: next to this script, else the
#                                            #  cross build's target/aarch64-unknown-linux-gnu/release/)
#
#   /opt/rgf/bin/rgf-controller          the binary, with cap_sys_nice,cap_ipc_lock+ep
#                                        (SCHED_FIFO and mlockall without root)
#   /etc/rgf/controller.toml, robot.toml, hal.toml, dingo_kinova.urdf
#                                        the configs from deploy/dinova/ (a changed file
#                                        already there is kept as FILE.bak.<time>)
#   /etc/rgf/rgf-controller.env          service settings (kept if present)
#   /etc/systemd/system/rgf-controller.service
#   user and group `rgf`                 the service runs as this user
#
# The installed config is checked with the installed binary; the script fails if it is
# invalid. It does not start the service: `systemctl enable --now rgf-controller`.
# Environment: PREFIX (/opt/rgf), CONFDIR (/etc/rgf), UNITDIR (/etc/systemd/system),
# DESTDIR (a staging root; then no user, no daemon-reload and no config check).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
deploy="$(dirname "$here")"
repo="$(dirname "$deploy")"
PREFIX="${PREFIX:-/opt/rgf}"
CONFDIR="${CONFDIR:-/etc/rgf}"
UNITDIR="${UNITDIR:-/etc/systemd/system}"
DESTDIR="${DESTDIR:-}"

bin="${1:-}"
if [ -z "$bin" ]; then
    for c in "$here/rgf-controller" "$deploy/rgf-controller" \
        "${CARGO_TARGET_DIR:-$repo/target}/aarch64-unknown-linux-gnu/release/rgf-controller"; do
        if [ -f "$c" ]; then bin="$c"; break; fi
    done
fi
[ -n "$bin" ] && [ -f "$bin" ] || { echo "no rgf-controller binary given or found (build it: deploy/orin/build.sh)" >&2; exit 1; }
if [ "$(id -u)" != 0 ] && [ -z "$DESTDIR" ]; then
    echo "run as root (sudo $0)" >&2
    exit 1
fi
if command -v file >/dev/null && ! file -L "$bin" | grep -q "aarch64"; then
    echo "warning: $bin is not an aarch64 binary: $(file -L "$bin")" >&2
fi

echo "binary   -> $DESTDIR$PREFIX/bin/rgf-controller"
install -D -m 0755 "$bin" "$DESTDIR$PREFIX/bin/rgf-controller"
if command -v setcap >/dev/null; then
    setcap cap_sys_nice,cap_ipc_lock+ep "$DESTDIR$PREFIX/bin/rgf-controller"
    getcap "$DESTDIR$PREFIX/bin/rgf-controller"
else
    echo "warning: setcap not found (apt-get install libcap2-bin); the service still gets" >&2
    echo "         the capabilities from its unit (AmbientCapabilities), manual runs do not" >&2
fi

install -d -m 0755 "$DESTDIR$CONFDIR"
stamp="$(date +%Y%m%d-%H%M%S)"
for f in controller.toml robot.toml hal.toml dingo_kinova.urdf; do
    dst="$DESTDIR$CONFDIR/$f"
    if [ -f "$dst" ] && ! cmp -s "$deploy/dinova/$f" "$dst"; then
        cp -p "$dst" "$dst.bak.$stamp"
        echo "config   -> $dst (previous kept as $f.bak.$stamp)"
    else
        echo "config   -> $dst"
    fi
    install -m 0644 "$deploy/dinova/$f" "$dst"
done
if [ -f "$DESTDIR$CONFDIR/rgf-controller.env" ]; then
    echo "settings    $DESTDIR$CONFDIR/rgf-controller.env kept"
else
    install -m 0644 "$here/rgf-controller.env" "$DESTDIR$CONFDIR/rgf-controller.env"
    echo "settings -> $DESTDIR$CONFDIR/rgf-controller.env"
fi
install -D -m 0644 "$here/rgf-controller.service" "$DESTDIR$UNITDIR/rgf-controller.service"
echo "unit     -> $DESTDIR$UNITDIR/rgf-controller.service"

if [ -n "$DESTDIR" ]; then
    echo "staged under $DESTDIR"
    exit 0
fi
if ! id rgf >/dev/null 2>&1; then
    useradd --system --no-create-home --home-dir /nonexistent --shell /usr/sbin/nologin rgf
    echo "user rgf created"
fi
if [ -d /run/systemd/system ]; then
    systemctl daemon-reload
fi
echo "checking the installed config:"
"$PREFIX/bin/rgf-controller" check-config "$CONFDIR/controller.toml"
cat <<MSG

Installed. Next:
  deploy/orin/can-up.sh check vcan0          # the Puma bus (see can-up.sh for can0)
  systemctl enable --now rgf-controller      # start now and at boot
  systemctl status rgf-controller; journalctl -u rgf-controller -f
MSG
