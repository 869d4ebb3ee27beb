//! Closed loop over the mock HAL: a goal past the far edge of a table pulls the robot at
//! full speed toward it. With the deployed settings (8 fabric substeps per 25 Hz tick,
//! implicit damping, the braking governor) no collision sphere may touch the table box;
//! with one explicit step per tick and no governor (the reference's integration) the
//! chassis drives into it. The second half is what makes the first able to fail: same
//! scene, same seed, only those three settings differ.

mod common;
mod mock_loop;

use nalgebra::{Matrix3, Vector3};
use rgf_controller::fabrics::{Obstacle, Shape};
use rgf_controller::kinematics::Data;
use rgf_controller::rt::config::ControllerConfig;
use rgf_controller::rt::{Input, ObstacleSet, Source, Subgoal};
use rgf_hal::{Robot, Time};
use std::time::Duration;

/// A 0.5 m × 1.2 m table, 0.42 m high, its near edge at x = −0.25 m.
fn table() -> Obstacle {
    Obstacle::fixed(Shape::Box {
        center: Vector3::new(0.0, 0.0, 0.21),
        rotation: Matrix3::identity(),
        half_extents: Vector3::new(0.25, 0.6, 0.21),
    })
}

/// Smallest clearance (m) between any robot sphere and the table over 12 s, driving from
/// x = −1.5 m toward a tool goal 0.25 m past the table's far edge (out of reach).
fn min_table_clearance(deployed: bool) -> f64 {
    at_table(deployed, -1.5, [0.5, 0.0, 0.6], None).0
}

/// The closed loop of [`min_table_clearance`] from base x = `start_x` toward tool goal
/// `goal` (orientation `xyzw` if given): smallest clearance to the table (m) and the
/// ticks the controller held because the goal was inside it.
fn at_table(deployed: bool, start_x: f64, goal: [f64; 3], xyzw: Option<[f64; 4]>) -> (f64, u64) {
    let edit = |cfg: &mut ControllerConfig| {
        if !deployed {
            cfg.rt.substeps = 1;
            cfg.fabrics.implicit_damping = false;
            cfg.rt.braking_governor = false;
        }
    };
    let (model, mut ctrl, mut hw, t0) = mock_loop::deployed(edit, [start_x, 0.0, 0.0]);
    let table = table();
    let mut kin = Data::new(&model);
    let mut min_c = f64::INFINITY;
    for k in 0..300u64 {
        let now: Time = t0 + Duration::from_millis(40 * k);
        let mut set = heapless::Vec::new();
        set.push(table).expect("capacity");
        ctrl.handle(
            now,
            Input::Obstacles(ObstacleSet {
                source: Source::Perception,
                stamp: now,
                obstacles: set,
            }),
        );
        let mut sg = Subgoal::at(k + 1, now, 0.5, goal);
        sg.orientation = xyzw;
        ctrl.handle(now, Input::Subgoal(sg));
        let read = mock_loop::read(&model, &mut kin, &mut hw, now);
        if read.is_ok() {
            for (i, sp) in model.spheres().iter().enumerate() {
                let d = table.shape.distance(&kin.spheres[i].p);
                min_c = min_c.min(d.core - sp.radius);
            }
        }
        let cmd = ctrl.tick(now, read.as_ref().map_err(|k| *k));
        let _ = hw.write(now, &cmd);
        // The reported tool position is the measured state's (FK of what was read), not
        // the last substep's prediction.
        if read.is_ok() && k > 0 {
            let ee = kin.frame_position(model.ee_frame());
            let off = (ctrl.ee_position() - ee).norm();
            assert!(
                off < 1e-12,
                "tick {k}: ee_position {off:e} m from the measured FK"
            );
            let e = ctrl.ee_error().expect("subgoal");
            let want = (ee - Vector3::from(goal)).norm();
            assert!((e - want).abs() < 1e-12, "tick {k}: ee_error {e} vs {want}");
        }
    }
    (min_c, ctrl.stats.goal_inside_obstacle_ticks)
}

#[test]
fn deployed_settings_keep_the_chassis_off_the_table() {
    let c = min_table_clearance(true);
    eprintln!("deployed settings: min clearance to the table {c:.4} m");
    assert!(
        c > 0.0,
        "deployed integration touched the table: clearance {c:.3} m"
    );
}

#[test]
fn one_explicit_step_per_tick_drives_into_the_table() {
    let c = min_table_clearance(false);
    eprintln!("one explicit step per tick: min clearance to the table {c:.4} m");
    assert!(
        c < 0.0,
        "expected the single explicit step to penetrate (clearance {c:.3} m); if it no \
         longer does, the companion test above proves nothing"
    );
}

/// A tool goal inside the table top (tool pointing down, 12 cm below the top, over the
/// table's middle) can only be reached through the table; pursuing it left the gripper
/// sphere 4.3 cm inside (the arm driver ramps at robot.toml's limits, slower than the
/// governor assumes). The controller holds instead and counts it; a goal 3 cm above the
/// top is pursued as usual.
#[test]
fn goal_inside_the_table_is_held_not_pursued() {
    let down = Some([0.0, 1.0, 0.0, 0.0]);
    let (c, held) = at_table(true, -1.0, [0.0, 0.0, 0.30], down);
    eprintln!("goal inside the table: min clearance {c:.4} m, {held} ticks held");
    assert!(c > 0.0, "clearance {c:.4} m");
    assert!(held > 250, "held {held} of 300 ticks");
    let (c, held) = at_table(true, -1.0, [0.0, 0.0, 0.45], down);
    eprintln!("goal 3 cm above the table: min clearance {c:.4} m, {held} ticks held");
    assert_eq!(held, 0);
    assert!(c > 0.0, "clearance {c:.4} m");
}
