//! The Dingo driver over a real Linux SocketCAN `vcan0`, against simulated Pumas.
//!
//! This machine's kernel has no CAN, so the host test (`vcan_dingo_in_vm`) boots a small VM:
//! Debian's kernel under `qemu-system-x86_64` (TCG), with an initramfs (written here, newc
//! cpio) holding busybox, the `can`, `can-raw`, `can-dev` and `vcan` modules, this test binary
//! and its shared libraries. The VM's `/init` loads the modules, creates `vcan0` and runs this
//! binary's `vcan_inner` test, which opens two sockets on `vcan0`: simulated Pumas on one
//! thread, the real `DingoBase<SocketCanTransport>` on the wall clock on the other.
//!
//! Needs (Debian): `qemu-system-x86 linux-image-amd64 busybox-static`. Without them the test
//! prints why and passes, unless `RGF_REQUIRE_VCAN=1` (CI sets it) makes it fail.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rgf_hal::can::{CanFrame, CanTransport, SocketCanTransport};
use rgf_hal::config::HalConfig;
use rgf_hal::dingo::{DingoBase, DingoParams};
use rgf_hal::puma::codec::mode;
use rgf_hal::puma::sim::{PumaBank, SimPumaParams};
use rgf_hal::traits::Base;
use rgf_hal::{BodyTwist, Clock, Lifecycle, Time, WallClock};

const MARK: &str = "RGF-VCAN-RESULT";

fn hal_config() -> HalConfig {
    // The drivers' limits come from the robot model (robot.toml and its URDF; embedded: the
    // VM has no checkout).
    let robot = rgf_controller::config::RobotConfig::from_toml_str(
        include_str!("../../deploy/dinova/robot.toml"),
        "robot.toml",
    )
    .unwrap();
    let model = rgf_controller::model::Model::<9>::from_urdf_str(
        include_str!("../../deploy/dinova/dingo_kinova.urdf"),
        "dingo_kinova.urdf",
        &robot,
        "robot.toml",
    )
    .unwrap();
    HalConfig::from_toml_str(
        include_str!("../../deploy/dinova/hal.toml"),
        "hal.toml",
        &rgf_controller::app::model_limits(&model),
    )
    .unwrap()
}

/// Runs inside the VM only.
#[test]
fn vcan_inner() {
    if std::env::var("RGF_VCAN_INNER").is_err() {
        return;
    }
    let cfg = hal_config();
    let params = DingoParams::from_config(&cfg.dingo);
    let clock = WallClock::new();
    let stop = Arc::new(AtomicBool::new(false));

    // Simulated Pumas on their own socket.
    let devices = params.devices;
    let stop2 = stop.clone();
    let sim = std::thread::spawn(move || {
        let mut sock = SocketCanTransport::open("vcan0").expect("sim socket on vcan0");
        let mut bank = PumaBank::new(&devices, SimPumaParams::default(), 7);
        let mut replies: Vec<CanFrame> = Vec::with_capacity(256);
        while !stop2.load(Ordering::Relaxed) {
            let now = clock.now();
            bank.step(now, &mut |f| replies.push(f));
            while let Ok(Some(f)) = sock.recv() {
                bank.handle(&f, clock.now(), &mut |r| replies.push(r));
            }
            for r in replies.drain(..) {
                let _ = sock.send(&r);
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        bank
    });

    let mut clk = clock;
    let mut base = DingoBase::socketcan(params, "vcan0");
    base.configure(&mut clk).expect("configure over vcan0");
    let t0 = Instant::now();
    base.activate(&mut clk).expect("activate over vcan0");
    println!("activation over vcan0 took {:?}", t0.elapsed());

    // A third socket puts junk on the bus.
    let mut junk = SocketCanTransport::open("vcan0").unwrap();
    junk.send(&CanFrame {
        id: 0x0202_1542,
        extended: true,
        rtr: false,
        len: 2,
        data: [1; 8],
    })
    .unwrap();
    junk.send(&CanFrame {
        id: 0x123,
        extended: false,
        rtr: false,
        len: 1,
        data: [0; 8],
    })
    .unwrap();

    // 2 s at 25 Hz on absolute deadlines.
    let mut deadline = clk.now();
    let mut last = None;
    for _ in 0..50 {
        deadline += Duration::from_millis(40);
        clk.sleep_until(deadline);
        let now = clk.now();
        last = Some(base.read(now).expect("read over vcan0"));
        base.write(
            now,
            BodyTwist {
                vx: 0.3,
                vy: 0.0,
                wz: 0.0,
            },
        )
        .expect("write over vcan0");
    }
    let s = last.unwrap();
    let stats = base.stats();
    println!("pose after 2 s at 0.3 m/s: {:?}; stats {stats:?}", s.pose);
    assert!(s.pose[0] > 0.4 && s.pose[0] < 0.6, "x = {}", s.pose[0]);
    assert!((s.twist.vx - 0.3).abs() < 0.03, "vx = {}", s.twist.vx);
    assert!(stats.decode_errors >= 2, "junk frames counted: {stats:?}");
    base.deactivate(&mut clk).expect("deactivate");
    std::thread::sleep(Duration::from_millis(50));
    stop.store(true, Ordering::Relaxed);
    let bank = sim.join().unwrap();
    for d in &bank.devices {
        assert_eq!(
            d.mode(),
            mode::VOLTAGE,
            "device {} left speed mode",
            d.device
        );
        assert_eq!(d.setpoint_rpm(), 0.0);
    }
    let _ = Time::ZERO;
}

fn find_tools() -> Result<(PathBuf, PathBuf, PathBuf, PathBuf), String> {
    let qemu =
        which("qemu-system-x86_64").ok_or("qemu-system-x86_64 not found (apt: qemu-system-x86)")?;
    let busybox = ["/bin/busybox", "/usr/bin/busybox"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
        .ok_or("busybox not found (apt: busybox-static)")?;
    let mut kernels: Vec<PathBuf> = std::fs::read_dir("/boot")
        .map_err(|e| format!("/boot: {e}"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("vmlinuz-"))
        })
        .collect();
    kernels.sort();
    let kernel = kernels
        .pop()
        .ok_or("no /boot/vmlinuz-* (apt: linux-image-amd64)")?;
    let ver = kernel
        .file_name()
        .unwrap()
        .to_string_lossy()
        .trim_start_matches("vmlinuz-")
        .to_string();
    let mods = PathBuf::from(format!("/lib/modules/{ver}/kernel"));
    if !mods.join("drivers/net/can/vcan.ko").exists() {
        return Err(format!("{} has no vcan.ko", mods.display()));
    }
    Ok((qemu, busybox, kernel, mods))
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| Path::new(d).join(name))
        .find(|p| p.exists())
}

/// newc cpio writer (enough for an initramfs).
struct Cpio {
    out: Vec<u8>,
    ino: u32,
}

impl Cpio {
    fn entry(&mut self, name: &str, mode: u32, data: &[u8]) {
        self.ino += 1;
        let hdr =
            format!(
            "070701{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}{:08X}",
            self.ino, mode, 0, 0, 1, 0, data.len(), 0, 0, 0, 0, name.len() + 1, 0
        );
        self.out.extend_from_slice(hdr.as_bytes());
        self.out.extend_from_slice(name.as_bytes());
        self.out.push(0);
        while self.out.len() & 3 != 0 {
            self.out.push(0);
        }
        self.out.extend_from_slice(data);
        while self.out.len() & 3 != 0 {
            self.out.push(0);
        }
    }
    fn dir(&mut self, name: &str) {
        self.entry(name, 0o040755, &[]);
    }
    fn file(&mut self, name: &str, mode: u32, data: &[u8]) {
        self.entry(name, 0o100000 | mode, data);
    }
    fn symlink(&mut self, name: &str, target: &str) {
        self.entry(name, 0o120777, target.as_bytes());
    }
    fn finish(mut self) -> Vec<u8> {
        self.entry("TRAILER!!!", 0, &[]);
        self.out
    }
}

fn shared_libs(bin: &Path) -> Vec<PathBuf> {
    let out = std::process::Command::new("ldd")
        .arg(bin)
        .output()
        .expect("ldd");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            l.split_whitespace()
                .find(|w| w.starts_with('/'))
                .map(PathBuf::from)
        })
        .collect()
}

#[test]
fn vcan_dingo_in_vm() {
    if std::env::var("RGF_VCAN_INNER").is_ok() {
        return;
    }
    let required = std::env::var("RGF_REQUIRE_VCAN").is_ok_and(|v| v == "1");
    let (qemu, busybox, kernel, mods) = match find_tools() {
        Ok(t) => t,
        Err(why) if !required => {
            eprintln!("SKIPPED vcan VM test: {why} (set RGF_REQUIRE_VCAN=1 to make this fail)");
            return;
        }
        Err(why) => panic!("vcan VM test: {why}"),
    };
    let me = std::env::current_exe().unwrap();
    let mut c = Cpio {
        out: Vec::new(),
        ino: 0,
    };
    for d in [
        "bin",
        "proc",
        "sys",
        "dev",
        "tmp",
        "lib",
        "lib64",
        "lib/x86_64-linux-gnu",
        "mods",
    ] {
        c.dir(d);
    }
    c.file("bin/busybox", 0o755, &std::fs::read(&busybox).unwrap());
    for a in ["sh", "insmod", "ip", "mount", "poweroff", "echo"] {
        c.symlink(&format!("bin/{a}"), "busybox");
    }
    for m in [
        "net/can/can.ko",
        "net/can/can-raw.ko",
        "drivers/net/can/dev/can-dev.ko",
        "drivers/net/can/vcan.ko",
    ] {
        let name = Path::new(m)
            .file_name()
            .unwrap()
            .to_string_lossy()
            .to_string();
        c.file(
            &format!("mods/{name}"),
            0o644,
            &std::fs::read(mods.join(m)).unwrap(),
        );
    }
    for lib in shared_libs(&me) {
        let rel = lib.to_string_lossy().trim_start_matches('/').to_string();
        let real = std::fs::canonicalize(&lib).unwrap();
        c.file(&rel, 0o755, &std::fs::read(real).unwrap());
    }
    c.file("testbin", 0o755, &std::fs::read(&me).unwrap());
    let init = format!(
        "#!/bin/sh\nmount -t proc proc /proc\nmount -t sysfs sys /sys\nmount -t devtmpfs dev /dev\n\
         for m in can can-raw can-dev vcan; do insmod /mods/$m.ko || echo insmod $m failed; done\n\
         ip link add dev vcan0 type vcan && ip link set vcan0 up\n\
         RGF_VCAN_INNER=1 /testbin --exact vcan_inner --nocapture --test-threads=1\n\
         echo {MARK} rc=$?\npoweroff -f\n"
    );
    c.file("init", 0o755, init.as_bytes());
    let dir = std::env::temp_dir().join(format!("rgf-vcan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let initrd = dir.join("initrd.cpio");
    std::fs::write(&initrd, c.finish()).unwrap();

    let t0 = Instant::now();
    let child = std::process::Command::new(qemu)
        .args([
            "-machine",
            "q35",
            "-accel",
            "tcg",
            "-m",
            // The initramfs holds this (debug) test binary, about 160 MB, unpacked into a
            // tmpfs of half the VM's memory: 512 MB stopped fitting ("Initramfs unpacking
            // failed: write error", 2026-12-21).
            "1024",
            "-smp",
            "2",
            "-nographic",
            "-no-reboot",
        ])
        .args(["-monitor", "none", "-serial", "stdio"])
        .arg("-kernel")
        .arg(&kernel)
        .arg("-initrd")
        .arg(&initrd)
        .args(["-append", "console=ttyS0 rdinit=/init panic=-1 quiet"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start qemu");
    // Watchdog: kill the VM after 240 s.
    let pid = child.id();
    let done = Arc::new(AtomicBool::new(false));
    let done2 = done.clone();
    std::thread::spawn(move || {
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(240) {
            if done2.load(Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        let _ = std::process::Command::new("kill")
            .arg("-9")
            .arg(pid.to_string())
            .status();
    });
    let out = child.wait_with_output().unwrap();
    done.store(true, Ordering::Relaxed);
    let _ = std::fs::remove_dir_all(&dir);
    let log = String::from_utf8_lossy(&out.stdout);
    println!("---- VM console ({:?}) ----\n{log}\n----", t0.elapsed());
    let rc = log.lines().find_map(|l| {
        l.split_once(&format!("{MARK} rc="))
            .map(|(_, r)| r.trim().to_string())
    });
    assert_eq!(
        rc.as_deref(),
        Some("0"),
        "inner test in the VM failed; console above; stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        log.contains("test result: ok. 1 passed"),
        "inner test did not run"
    );
}
