//! One safety episode: the deployed controller on the mock HAL through the real loop
//! ([`crate::rt::run_loop`] on a simulated clock). Its hook, once per tick, scores the
//! simulated robot's true state at the previous reads ([`MockRobot::truth`]: not what the
//! drivers report, whose noise would count a robot at rest as moving), moves the
//! obstacles and sends them (a perception at the loop rate) and re-sends the current
//! subgoal (valid 0.5 s, as the planner does).

use super::score::{EpisodeScore, Scorer};
use super::world::World;
use crate::app::Setup;
use crate::fabrics::Obstacles;
use crate::rt::{run_loop, Controller, Input, ObstacleSet, RunOptions, Source, Subgoal, Telemetry};
use heapless::spsc::Queue;
use rgf_hal::mock::gripper::MockGripper;
use rgf_hal::mock::{MockRobot, TrueState};
use rgf_hal::{Clock, ErrorType, Lifecycle, LifecycleState, Robot, RobotState, SimClock, Time};
use std::cell::RefCell;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// What one episode produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeResult {
    /// Ground truth.
    pub score: EpisodeScore,
    /// Why the loop ended ("duration" when it ran its course).
    pub stop_reason: String,
    /// Simulated seconds run.
    pub sim_s: f64,
    /// Thread CPU seconds of the loop (controller, mock HAL, scoring).
    pub cpu_s: f64,
    /// Thread CPU seconds of the scoring inside that.
    pub score_cpu_s: f64,
    /// Ticks the controller held a goal inside a box.
    pub goal_inside_obstacle_ticks: u64,
    /// Median tick compute time (µs).
    pub step_us_p50: f64,
}

/// CPU time of the calling thread (s).
pub fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// The mock robot as the loop drives it, noting its true state at every read for the
/// scorer (the loop itself sees only what the drivers report).
struct Observed<'a> {
    hw: &'a mut MockRobot,
    truth: &'a RefCell<Vec<(Time, TrueState)>>,
}

impl ErrorType for Observed<'_> {
    type Error = <MockRobot as ErrorType>::Error;
}

impl Lifecycle for Observed<'_> {
    fn lifecycle_state(&self) -> LifecycleState {
        self.hw.lifecycle_state()
    }
    fn configure(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.hw.configure(clock)
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.hw.activate(clock)
    }
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.hw.deactivate(clock)
    }
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.hw.shutdown(clock)
    }
}

impl Robot for Observed<'_> {
    fn read(&mut self, now: Time) -> Result<RobotState, Self::Error> {
        let r = self.hw.read(now);
        self.truth.borrow_mut().push((now, self.hw.truth()));
        r
    }
    fn write(&mut self, now: Time, qd: &[f64; rgf_hal::ROBOT_DOF]) -> Result<(), Self::Error> {
        self.hw.write(now, qd)
    }
}

/// One tick as the controller saw it, for tracing an episode (`rgf-bench safety --show
/// --trace`).
#[derive(Debug, Clone, Copy)]
pub struct TraceRow<'a> {
    /// Episode time of the tick (s).
    pub t_s: f64,
    /// The tick's telemetry (measured state, command sent).
    pub telemetry: &'a Telemetry,
    /// The controller after the tick (governor and limit factors, obstacles).
    pub controller: &'a Controller,
}

/// Runs `world` with `ctrl` (built from `setup`, possibly with changed settings) on a mock
/// HAL seeded with `hal_seed`.
pub fn run(setup: &Setup, ctrl: Controller, world: &World, hal_seed: u64) -> EpisodeResult {
    run_traced(setup, ctrl, world, hal_seed, &mut |_| {})
}

/// [`run`], calling `trace` once per tick.
pub fn run_traced(
    setup: &Setup,
    mut ctrl: Controller,
    world: &World,
    hal_seed: u64,
    trace: &mut dyn FnMut(&TraceRow<'_>),
) -> EpisodeResult {
    let rt = &setup.loaded.config.rt;
    let reaction_s = super::score::reaction_time(rt);
    let mut hal = setup.hal.clone();
    hal.mock.seed = hal_seed;
    hal.mock.arm.initial_positions = world.arm;
    let mut hw = MockRobot::from_config(&hal);
    // The hand is in the loop as on the robot (it is not commanded here); it comes up on
    // its own clock, beside the robot, so an episode starts when it did without a hand.
    let mut gripper = MockGripper::from_config(&hal);
    let mut hand_clock = SimClock::default();
    let mut clock = SimClock::default();
    let setup_err = hw
        .configure(&mut clock)
        .and_then(|()| hw.activate(&mut clock))
        .map_err(|e| e.to_string())
        .and_then(|()| {
            gripper
                .configure(&mut hand_clock)
                .and_then(|()| gripper.activate(&mut hand_clock))
                .map_err(|e| format!("gripper: {e}"))
        })
        .err();
    if let Some(e) = setup_err {
        return EpisodeResult {
            score: Scorer::new(&setup.model, world, reaction_s).finish(0.0),
            stop_reason: format!("mock HAL did not start: {e}"),
            sim_s: 0.0,
            cpu_s: 0.0,
            score_cpu_s: 0.0,
            goal_inside_obstacle_ticks: 0,
            step_us_p50: 0.0,
        };
    }
    hw.place_base(world.base);
    let t0 = clock.now();
    let mut inputs: Queue<Input, 2> = Queue::new();
    let (_tx, mut rx) = inputs.split();
    let mut tq: Queue<Telemetry, 4> = Queue::new();
    let (mut ttx, mut trx) = tq.split();
    let mut scorer = Scorer::new(&setup.model, world, reaction_s);
    // Drained every tick: holds one or two reads.
    let truth: RefCell<Vec<(Time, TrueState)>> = RefCell::new(Vec::with_capacity(8));
    let mut score_cpu = 0.0;
    let mut seq = 0u64;
    let cpu0 = thread_cpu_s();
    let ep_t = |now: Time| now.secs_since(t0);
    {
        let mut hook = |now: Time, c: &mut Controller| {
            let s0 = thread_cpu_s();
            for (t, s) in truth.borrow_mut().drain(..) {
                scorer.add(ep_t(t), &s.q, &s.qd);
            }
            while let Some(s) = trx.dequeue() {
                trace(&TraceRow {
                    t_s: ep_t(s.now),
                    telemetry: &s,
                    controller: c,
                });
            }
            score_cpu += thread_cpu_s() - s0;
            let t = ep_t(now);
            let mut set = Obstacles::new();
            for b in &world.bodies {
                // Capacity 32 ≥ MAX_BODIES: cannot fail.
                let _ = set.push(b.at(t));
            }
            c.handle(
                now,
                Input::Obstacles(ObstacleSet {
                    source: Source::Perception,
                    stamp: now,
                    obstacles: set,
                }),
            );
            if let Some(g) = world.goals.iter().rev().find(|g| g.from_s <= t) {
                seq += 1;
                let mut sg = Subgoal::at(seq, now, 0.5, g.position);
                sg.orientation = g.orientation;
                c.handle(now, Input::Subgoal(sg));
            }
        };
        let stop = AtomicBool::new(false);
        let opts = RunOptions {
            until: Some(t0 + Duration::from_secs_f64(world.duration_s)),
            stop: &stop,
            sim_time: true,
        };
        let mut observed = Observed {
            hw: &mut hw,
            truth: &truth,
        };
        let rep = run_loop(
            &mut ctrl,
            &mut observed,
            &mut gripper,
            &mut clock,
            &mut rx,
            Some(&mut ttx),
            &mut hook,
            &opts,
        );
        for (t, s) in truth.borrow_mut().drain(..) {
            scorer.add(ep_t(t), &s.q, &s.qd);
        }
        let cpu_s = thread_cpu_s() - cpu0;
        let sim_s = ep_t(clock.now());
        // Deactivation ends the episode; a failure there is reported, not hidden.
        let stop_reason = match hw.deactivate(&mut clock) {
            Ok(()) => rep.stop_reason,
            Err(e) => format!("{}; deactivate: {e}", rep.stop_reason),
        };
        EpisodeResult {
            score: scorer.finish(sim_s.min(world.duration_s)),
            stop_reason,
            sim_s,
            cpu_s,
            score_cpu_s: score_cpu,
            goal_inside_obstacle_ticks: rep.goal_inside_obstacle_ticks,
            step_us_p50: rep.step_us_p50,
        }
    }
}
