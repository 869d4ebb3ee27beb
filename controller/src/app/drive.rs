//! Driving the loop: on its own thread with the ROS 2 bridge beside it, or alone with a
//! fixed subgoal from the command line and a progress line.

use super::cli::RunArgs;
use super::run::*;
use crate::app::Setup;
use crate::rt::{run_loop, Controller, Input, ObstacleSet, RunOptions, Source, Subgoal, Telemetry};
use crate::supervisor;
use heapless::spsc::Queue;
use rgf_hal::{Clock, Gripper, Robot, Time};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The loop with the ROS 2 bridge on a second thread; the bridge is up (its DDS threads
/// started) before the RT setup, so none of them inherits SCHED_FIFO.
#[cfg(feature = "ros2")]
pub(super) fn drive_ros<R: Robot, G: Gripper, C: Clock>(
    mut ctrl: Controller,
    mut rig: Rig<R, G>,
    mut clock: C,
    loop_now: &(dyn Fn() -> Time + Sync),
    args: &RunArgs,
    setup: &Setup,
    hw: Hw,
) -> Result<(Ran, BridgeReport), String> {
    use crate::ros::bridge;
    use rgf_ros::node;
    let rc = &setup.loaded.config;
    let bcfg = bridge::BridgeConfig {
        namespace: args.ns.clone().unwrap_or_else(|| rc.ros.namespace.clone()),
        domain_id: node::domain_id(rc.ros.domain_id)?,
        peers: args.peers.clone(),
        limits: crate::rt::input::InputLimits {
            workspace_min: rc.input.workspace_min,
            workspace_max: rc.input.workspace_max,
            max_age_s: rc.input.max_age_s,
        },
        fixed_subgoal: args.subgoal,
        fixed_validity_s: CLI_SUBGOAL_VALIDITY_S,
        diagnostics_period_s: 0.5,
        operator: setup.hal.operator.clone(),
    };
    let mut inputs: Queue<Input, { crate::rt::input::INPUT_QUEUE }> = Queue::new();
    let (mut tx, mut rx) = inputs.split();
    let mut telemetry: Queue<Telemetry, 64> = Queue::new();
    let (mut tel_tx, mut tel_rx) = telemetry.split();
    let stop = supervisor::stop_flag();
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let (bcfg, model, done) = (&bcfg, &setup.model, &done);
        let h = std::thread::Builder::new()
            .name("ros-bridge".into())
            .spawn_scoped(s, move || {
                bridge::run(
                    bcfg,
                    model,
                    hw,
                    &mut tx,
                    &mut tel_rx,
                    loop_now,
                    done,
                    ready_tx,
                )
            })
            .map_err(|e| format!("bridge thread: {e}"))?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                if h.join().is_err() {
                    tracing::error!("the ROS 2 bridge thread panicked after failing to start");
                }
                return Err(format!("ROS 2: {e} (run with --no-ros to go without)"));
            }
            Err(_) => return Err("ROS 2 bridge thread died".into()),
        }
        if !args.json {
            println!(
                "ROS 2: /{} on domain {}, peers {:?}",
                bcfg.namespace, bcfg.domain_id, bcfg.peers
            );
        }
        realtime(args, setup);
        // Activation (the arm waits for its first joint state) and deactivation (the stop
        // commands) need the bridge running.
        let result = rig.start(&mut clock).and_then(|()| {
            let until = args
                .duration
                .map(|d| clock.now() + Duration::from_secs_f64(d));
            let opts = RunOptions {
                until,
                stop,
                sim_time: false,
            };
            guarded(&mut rig, &mut clock, |rig, clock| {
                let report = run_loop(
                    &mut ctrl,
                    &mut rig.robot,
                    &mut rig.gripper,
                    clock,
                    &mut rx,
                    Some(&mut tel_tx),
                    &mut |_, c| supervise_tick(c),
                    &opts,
                );
                Ran {
                    report,
                    paused_subgoals: ctrl.stats.paused_subgoals,
                    // Inputs come through the bridge, which counts its own (BridgeReport).
                    inputs_dropped: 0,
                    finish_error: None,
                }
            })
        });
        let finished = match &result {
            Ok(_) => rig.finish(&mut clock),
            Err(_) => Ok(()),
        };
        done.store(true, Ordering::Release);
        let b = h
            .join()
            .map_err(|_| "ROS 2 bridge thread panicked".to_string())?;
        let mut report = result?;
        report.finish_error = finished.err();
        Ok((report, b))
    })
}

/// One progress line's worth of loop state: plain data, copied on the RT thread into a
/// lock-free queue and formatted and printed by the progress thread.
#[derive(Debug, Clone, Copy)]
struct Progress {
    /// Seconds since the loop started.
    t: f64,
    mode: crate::rt::Mode,
    ee: [f64; 3],
    clearance: f64,
}

pub(super) fn drive_local<R: Robot, G: Gripper, C: Clock>(
    mut ctrl: Controller,
    mut rig: Rig<R, G>,
    mut clock: C,
    args: &RunArgs,
    setup: &Setup,
) -> Result<Ran, String> {
    let mut inputs: Queue<Input, { crate::rt::input::INPUT_QUEUE }> = Queue::new();
    let (mut tx, mut rx) = inputs.split();
    let mut telemetry: Queue<Telemetry, 64> = Queue::new();
    let (mut tel_tx, mut tel_rx) = telemetry.split();
    let mut progress: Queue<Progress, 16> = Queue::new();
    let (mut prog_tx, mut prog_rx) = progress.split();
    let stop = supervisor::stop_flag();
    let subgoal = args.subgoal;
    let verbose = !args.json;
    let done = AtomicBool::new(false);
    let inputs_dropped = Cell::new(0u64);
    // The printer is started before the RT setup, so it does not inherit SCHED_FIFO.
    let report = std::thread::scope(|s| {
        let done = &done;
        let printer = std::thread::Builder::new()
            .name("progress".into())
            .spawn_scoped(s, move || loop {
                // Read the flag first: what was queued before it was set is printed below.
                let finished = done.load(Ordering::Acquire);
                while let Some(p) = prog_rx.dequeue() {
                    print_progress(&p, subgoal);
                }
                if finished {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            });
        realtime(args, setup);
        let report = rig.start(&mut clock).and_then(|()| {
            let start = clock.now();
            let until = args.duration.map(|d| start + Duration::from_secs_f64(d));
            let mut seq = 0u64;
            let mut last_sent: Option<Time> = None;
            let mut last_print = start;
            // The command-line subgoal is re-sent at 10 Hz through the same queue a
            // planner uses; without ROS 2 the command line is also the robot's perception
            // and declares the world free (`[input] obstacles_required`). Once a second (loop time) the newest telemetry sample is copied
            // into the progress queue: the RT thread neither formats nor prints.
            let mut hook = |now: Time, c: &mut Controller| {
                supervise_tick(c);
                if let Some(p) = subgoal {
                    if last_sent.is_none_or(|t| now.secs_since(t) >= 0.1) {
                        seq += 1;
                        let sub = Subgoal::at(seq, now, CLI_SUBGOAL_VALIDITY_S, p);
                        let free = ObstacleSet {
                            source: Source::Perception,
                            stamp: now,
                            obstacles: heapless::Vec::new(),
                        };
                        // Full (the loop is not taking inputs): counted and reported; the
                        // loop's own input timeouts stop the robot if it lasts.
                        for input in [Input::Subgoal(sub), Input::Obstacles(free)] {
                            if tx.enqueue(input).is_err() {
                                inputs_dropped.set(inputs_dropped.get() + 1);
                            }
                        }
                        last_sent = Some(now);
                    }
                }
                while let Some(t) = tel_rx.dequeue() {
                    if verbose && t.now.secs_since(last_print) >= 1.0 {
                        last_print = t.now;
                        // Queue full (the printer is behind): this line is skipped.
                        let _ = prog_tx.enqueue(Progress {
                            t: t.now.secs_since(start),
                            mode: t.mode,
                            ee: t.ee,
                            clearance: t.min_clearance,
                        });
                    }
                }
            };
            let opts = RunOptions {
                until,
                stop,
                sim_time: args.sim_time,
            };
            guarded(&mut rig, &mut clock, |rig, clock| {
                let report = run_loop(
                    &mut ctrl,
                    &mut rig.robot,
                    &mut rig.gripper,
                    clock,
                    &mut rx,
                    Some(&mut tel_tx),
                    &mut hook,
                    &opts,
                );
                Ran {
                    report,
                    paused_subgoals: ctrl.stats.paused_subgoals,
                    inputs_dropped: inputs_dropped.get(),
                    finish_error: None,
                }
            })
        });
        done.store(true, Ordering::Release);
        if printer.is_ok_and(|h| h.join().is_err()) {
            tracing::error!("the progress printer panicked");
        }
        report
    })?;
    let mut report = report;
    report.finish_error = rig.finish(&mut clock).err();
    Ok(report)
}

/// The once-a-second progress line (progress thread).
fn print_progress(p: &Progress, subgoal: Option<[f64; 3]>) {
    let err = subgoal
        .map(|g| {
            let d: f64 = (0..3).map(|i| (p.ee[i] - g[i]).powi(2)).sum();
            format!(" · error {:.3} m", d.sqrt())
        })
        .unwrap_or_default();
    println!(
        "t = {:5.1} s · {:?} · tool at ({:+.3}, {:+.3}, {:+.3}){err} · clearance {:.3} m",
        p.t, p.mode, p.ee[0], p.ee[1], p.ee[2], p.clearance
    );
}
