//! What the drives do when the controller process dies: nobody writes any more, only the
//! devices run on. On the simulated Dingo the Pumas' own command timeout
//! (`[mock.base] puma_command_timeout_s`, 0.5 s) zeroes their set-point and the wheels ramp
//! down at the motor acceleration limit. The real Puma firmware's timeout is unverified on
//! hardware (puma-can.md); this measures the simulated device only.

use rgf_hal::can::CanTransport;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Lifecycle, Robot, SimClock, Time};
use rgf_system_tests::setup;
use std::time::Duration;

fn max_rpm(r: &mut MockRobot) -> f64 {
    r.bus_mut()
        .bank
        .devices
        .iter()
        .map(|d| d.rpm().abs())
        .fold(0.0, f64::max)
}

#[test]
fn when_the_process_dies_the_simulated_pumas_stop_by_themselves() {
    let s = setup();
    let timeout = s.hal.mock.base.puma_command_timeout_s;
    let mut r = MockRobot::from_config(&s.hal);
    let mut clock = SimClock::default();
    r.configure(&mut clock).unwrap();
    r.activate(&mut clock).unwrap();
    let period = Duration::from_millis(40);
    let mut cmd = [0.0; 9];
    cmd[0] = 0.5; // base forward, m/s
    for _ in 0..75 {
        clock.advance(period);
        let now = clock.now();
        r.read(now).unwrap();
        r.write(now, &cmd).unwrap();
    }
    let driving = max_rpm(&mut r);
    assert!(driving > 1000.0, "not driving: {driving} RPM");
    // The process dies: no read, no write; the bus and the devices run on.
    let died: Time = clock.now();
    let step = Duration::from_millis(5);
    let mut still_at_timeout = 0.0;
    let mut stopped_at = None;
    while clock.now().secs_since(died) < 3.0 {
        clock.advance(step);
        let now = clock.now();
        r.bus_mut().advance(now);
        let t = now.secs_since(died);
        let rpm = max_rpm(&mut r);
        if t <= timeout - 0.05 {
            still_at_timeout = rpm;
        }
        if stopped_at.is_none() && rpm < 1.0 {
            stopped_at = Some(t);
        }
    }
    let stopped_at = stopped_at.expect("the wheels never stopped");
    println!(
        "driving at {driving:.0} motor RPM; {still_at_timeout:.0} RPM just before the {timeout} s \
         Puma command timeout; all wheels below 1 RPM {stopped_at:.3} s after the last command"
    );
    // Until the timeout the Pumas hold the last set-point; then they stop by themselves.
    assert!(
        still_at_timeout > 0.9 * driving,
        "{still_at_timeout} vs {driving}"
    );
    assert!(
        stopped_at > timeout && stopped_at < timeout + 1.0,
        "{stopped_at}"
    );
}
