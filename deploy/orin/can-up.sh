#!/usr/bin/env bash
# Brings up the CAN interface the Dingo's Puma motor drivers are on (run as root), and
# checks it. hal.toml's `dingo.interface` must name the interface brought up here.
#
#   deploy/orin/can-up.sh check [IFACE]   # is IFACE (default vcan0) up? (changes nothing)
#   deploy/orin/can-up.sh slcan           # stock Dingo: the MCU's SLCAN-over-UDP bridge -> vcan0
#   deploy/orin/can-up.sh can0 [BITRATE]  # a real CAN controller wired to the Puma bus
#   deploy/orin/can-up.sh vcan [IFACE]    # a virtual bus for a bench test (no motors)
#
# 1. Stock Dingo (hal.toml default, interface = "vcan0"). The PC has no CAN controller:
#    the MCU (192.168.131.2) tunnels SLCAN over UDP port 11412; socat turns it into the pty
#    /dev/ttycan0 and slcand attaches that as the slcan interface `vcan0` (despite the name,
#    not a vcan device), 1 Mbit/s SLCAN setting (-s8), txqueuelen 100. Clearpath's
#    can-udp-bridge service (dingo_bringup) normally does this at boot, so `check` is usually
#    all that is needed; `slcan` repeats it by hand. Never set a bitrate on this interface.
#    (docs/reference/puma-can.md §0.1.)
# 2. A real CAN controller (the Orin's MTTCAN on its CAN header with a transceiver, or a
#    USB adapter) wired to the Puma bus: set interface = "can0" in hal.toml. The physical
#    Puma bus bitrate is not stated in Clearpath's sources; 1 Mbit/s is the assumption
#    here: check it before driving.
# 3. A vcan device, for testing the HAL against simulated Pumas without hardware.
#
# Only one master on the Puma bus: stop Clearpath's base driver (its Puma controller)
# before starting rgf-controller with --hal dingo-kinova, or the two fight over the wheels.
set -euo pipefail

mode="${1:-check}"

is_up() {
    ip link show "$1" 2>/dev/null | grep -q "state UP\|state UNKNOWN\|<.*UP.*>"
}

check() {
    local ifc="$1"
    if ! ip link show "$ifc" >/dev/null 2>&1; then
        echo "$ifc: no such interface" >&2
        return 1
    fi
    ip -details link show "$ifc"
    if is_up "$ifc"; then
        echo "$ifc: up"
    else
        echo "$ifc: exists but is down (ip link set $ifc up)" >&2
        return 1
    fi
    if command -v candump >/dev/null; then
        echo "traffic on $ifc for 1 s (candump, can-utils):"
        timeout 1 candump -ta "$ifc" 2>/dev/null | head -20 || true
    fi
}

case "$mode" in
    check)
        check "${2:-vcan0}"
        ;;
    slcan)
        # The steps of Clearpath's dingo_bringup can-udp-bridge.sh as puma-can.md §0.1
        # describes them (that script is the reference; stop its service
        # first if it runs: only one bridge may own UDP port 11412).
        modprobe can
        modprobe can_raw
        modprobe slcan
        command -v socat >/dev/null || { echo "needs socat (apt-get install socat)" >&2; exit 1; }
        command -v slcand >/dev/null || { echo "needs slcand (apt-get install can-utils)" >&2; exit 1; }
        socat "udp4-datagram:192.168.131.2:11412,bind=:11412" \
            "pty,link=/dev/ttycan0,raw,echo=0" &
        for _ in $(seq 50); do [ -e /dev/ttycan0 ] && break; sleep 0.1; done
        slcand -o -c -F -s8 /dev/ttycan0 vcan0 &
        for _ in $(seq 50); do ip link show vcan0 >/dev/null 2>&1 && break; sleep 0.1; done
        ip link set vcan0 txqueuelen 100
        ip link set vcan0 up
        check vcan0
        echo "bridge running (socat and slcand in the background; kill them to take it down)"
        ;;
    can0)
        bitrate="${2:-1000000}"
        modprobe can
        modprobe can_raw
        modprobe mttcan 2>/dev/null || true   # the Orin's on-chip controller; USB adapters load their own driver
        ip link set can0 down 2>/dev/null || true
        ip link set can0 type can bitrate "$bitrate" restart-ms 100
        ip link set can0 txqueuelen 100
        ip link set can0 up
        check can0
        echo "now set interface = \"can0\" in /etc/rgf/hal.toml"
        ;;
    vcan)
        ifc="${2:-vcan0}"
        modprobe vcan
        ip link show "$ifc" >/dev/null 2>&1 || ip link add dev "$ifc" type vcan
        ip link set "$ifc" up
        check "$ifc"
        ;;
    *)
        sed -n '2,9p' "$0" >&2
        exit 2
        ;;
esac
