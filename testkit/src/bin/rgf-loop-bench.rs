//! Loop timing benchmark: wake-up error of the full controller loop (mock HAL, fabric step,
//! queues) against a bare `clock_nanosleep` loop measured in the same run, at a given rate.
//!
//! `rgf-loop-bench --rate 25 --seconds 60 [--json]` prints one JSON object per variant.

use clap::Parser;
use heapless::spsc::Queue;
use rgf_controller::app::Setup;
use rgf_controller::rt::clock::{setup_realtime, MonotonicClock};
use rgf_controller::rt::stats::Histogram;
use rgf_controller::rt::{run_loop, Controller, Input, RunOptions, Subgoal};
use rgf_hal::mock::gripper::MockGripper;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Lifecycle, Time};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "rgf-loop-bench",
    about = "Period error of the RT loop vs a bare clock_nanosleep loop"
)]
struct Cli {
    /// Loop rate (Hz).
    #[arg(long, default_value_t = 25.0)]
    rate: f64,
    /// Seconds per variant.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// The controller config.
    #[arg(long, default_value = "deploy/dinova/controller.toml")]
    config: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn print(
    cli: &Cli,
    variant: &str,
    fifo: bool,
    ticks: u64,
    overruns: u64,
    h: &Histogram,
    step: Option<&Histogram>,
) {
    let step_p50 = step.map(|s| s.quantile(0.5)).unwrap_or(0.0);
    let step_p99 = step.map(|s| s.quantile(0.99)).unwrap_or(0.0);
    if cli.json {
        println!(
            "{{\"variant\":\"{variant}\",\"rate_hz\":{},\"seconds\":{},\"sched_fifo\":{fifo},\"ticks\":{ticks},\"overruns\":{overruns},\"period_err_us_p50\":{},\"period_err_us_p99\":{},\"period_err_us_max\":{:.1},\"step_us_p50\":{step_p50},\"step_us_p99\":{step_p99}}}",
            cli.rate, cli.seconds, h.quantile(0.5), h.quantile(0.99), h.max()
        );
    } else {
        println!(
            "{variant:>10} @ {} Hz, {} s, SCHED_FIFO {fifo}: ticks {ticks}, overruns {overruns}, period error p50/p99/max {}/{}/{:.1} µs",
            cli.rate, cli.seconds, h.quantile(0.5), h.quantile(0.99), h.max()
        );
    }
}

fn main() {
    let cli = Cli::parse();
    let setup = Setup::load(&cli.config).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let rt = setup_realtime(setup.loaded.config.rt.priority, true);
    for w in &rt.warnings {
        eprintln!("warning: {w}");
    }
    let period = Duration::from_secs_f64(1.0 / cli.rate);

    // Bare loop: only clock_nanosleep on absolute deadlines.
    let mut clock = MonotonicClock::new();
    let mut h = Histogram::new(200_000);
    let mut next = clock.now();
    let end = next + Duration::from_secs_f64(cli.seconds);
    let mut ticks = 0;
    while next < end {
        next += period;
        clock.sleep_until(next);
        h.record(clock.now().saturating_since(next).as_secs_f64() * 1e6);
        ticks += 1;
    }
    print(&cli, "bare", rt.fifo, ticks, 0, &h, None);

    // The controller loop over the mock HAL, tracking a subgoal.
    let mut cfg = setup.loaded.config.rt;
    cfg.rate_hz = cli.rate;
    let c = &setup.loaded.config;
    let mut ctrl = Controller::new(
        setup.model.clone(),
        rgf_controller::fabrics::Fabric::new(c.fabrics).expect("validated"),
        cfg,
        c.input,
    );
    let mut robot = MockRobot::from_config(&setup.hal);
    let mut clock = MonotonicClock::new();
    robot.configure(&mut clock).expect("mock configures");
    robot.activate(&mut clock).expect("mock activates");
    let mut gripper = MockGripper::from_config(&setup.hal);
    gripper
        .configure(&mut clock)
        .expect("mock gripper configures");
    gripper
        .activate(&mut clock)
        .expect("mock gripper activates");
    let mut q: Queue<Input, 16> = Queue::new();
    let (mut tx, mut rx) = q.split();
    let stop = AtomicBool::new(false);
    let start = clock.now();
    let mut seq = 0;
    let goals = [[1.0, 0.4, 0.6], [0.2, -0.6, 0.8]];
    let mut hook = |now: Time, _c: &mut Controller| {
        seq += 1;
        // Alternate goals every 5 s so the robot keeps moving.
        let g = goals[(now.secs_since(start) / 5.0) as usize % 2];
        // Fed every tick and drained every tick: full means the loop stopped taking inputs,
        // which would make the figures meaningless.
        tx.enqueue(Input::Subgoal(Subgoal::at(seq, now, 0.5, g)))
            .expect("the loop takes its inputs every tick");
    };
    let opts = RunOptions {
        until: Some(start + Duration::from_secs_f64(cli.seconds)),
        stop: &stop,
        sim_time: false,
    };
    let rep = run_loop(
        &mut ctrl,
        &mut robot,
        &mut gripper,
        &mut clock,
        &mut rx,
        None,
        &mut hook,
        &opts,
    );
    print(
        &cli,
        "controller",
        rt.fifo,
        rep.ticks,
        rep.overruns,
        &ctrl.stats.period_err,
        Some(&ctrl.stats.step),
    );
    robot
        .deactivate(&mut clock)
        .expect("the mock robot deactivates");
}
