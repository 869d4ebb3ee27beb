//! The closed loop the controller's mock-HAL tests share: the deployed controller (its
//! config edited by the test) on an active mock robot.

use nalgebra::SVector;
use rgf_controller::app::Setup;
use rgf_controller::kinematics::{self, Data};
use rgf_controller::model::Model;
use rgf_controller::rt::config::ControllerConfig;
use rgf_controller::rt::Controller;
use rgf_hal::error::ErrorKind;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Lifecycle, Robot, RobotState, SimClock, Time};
use std::time::Duration;

/// The deployed model and controller (`edit` changes its config first) on an active mock
/// robot with its base at `base` ([x, y, yaw]); the first tick's time.
pub fn deployed(
    edit: impl FnOnce(&mut ControllerConfig),
    base: [f64; 3],
) -> (Model<9>, Controller, MockRobot, Time) {
    let setup = Setup::load(&super::common::repo("deploy/dinova/controller.toml")).expect("deploy");
    let mut cfg = setup.loaded.config.clone();
    edit(&mut cfg);
    let model = setup.model.clone();
    let ctrl = Controller::new(
        model.clone(),
        rgf_controller::fabrics::Fabric::new(cfg.fabrics).expect("params"),
        cfg.rt,
        cfg.input,
    );
    let mut hw = MockRobot::from_config(&setup.hal);
    let mut clock = SimClock::default();
    hw.configure(&mut clock).expect("configure");
    hw.activate(&mut clock).expect("activate");
    hw.place_base(base);
    let t0 = clock.now() + Duration::from_millis(40);
    (model, ctrl, hw, t0)
}

/// Reads the mock robot at `now`; on a good read, forward kinematics and the collision
/// spheres of the state read, in `kin`.
pub fn read(
    model: &Model<9>,
    kin: &mut Data<9>,
    hw: &mut MockRobot,
    now: Time,
) -> Result<RobotState, ErrorKind> {
    let read = hw.read(now).map_err(|e| rgf_hal::error::Error::kind(&e));
    if let Ok(s) = &read {
        let (q, qd) = (SVector::from(s.q), SVector::from(s.qd));
        kinematics::forward(model, kin, &q, &qd);
        kinematics::spheres(model, kin);
    }
    read
}
