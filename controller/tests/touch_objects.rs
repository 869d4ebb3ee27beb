//! Closed loop over the mock HAL: a small ball lies at the tool goal. The property: a
//! subgoal's touch (`fabrics/touch.rs`) lets the hand reach the ball — and nothing else
//! reaches it. The negative cases show the exemption is that narrow: without a touch, or
//! with the same ball reported by a peer robot instead of perception, the hand stays clear
//! of it (the governor's 1 cm margin).

mod common;
mod mock_loop;

use nalgebra::Vector3;
use rgf_controller::fabrics::{Obstacle, Shape, Touch};
use rgf_controller::kinematics::Data;
use rgf_controller::rt::{Input, ObstacleSet, Source, Subgoal};
use rgf_hal::{Robot, Time};
use std::time::Duration;

const BALL: [f64; 3] = [0.35, 0.0, 0.55];

#[derive(Clone, Copy, PartialEq)]
enum Case {
    Touch,
    NoTouch,
    FromPeer,
}

/// Smallest clearance (m) of the hand's spheres and of every other sphere to the ball over
/// 10 s, the base starting 0.9 m behind it.
fn run(case: Case) -> (f64, f64) {
    let (model, mut ctrl, mut hw, t0) = mock_loop::deployed(|_| {}, [BALL[0] - 0.9, 0.0, 0.0]);
    let ball = Obstacle::fixed(Shape::Sphere {
        center: Vector3::from(BALL),
        radius: 0.03,
    });
    let mut kin = Data::new(&model);
    let (mut hand, mut body) = (f64::INFINITY, f64::INFINITY);
    for k in 0..250u64 {
        let now: Time = t0 + Duration::from_millis(40 * k);
        let mut set = heapless::Vec::new();
        set.push(ball).expect("capacity");
        let source = if case == Case::FromPeer {
            // Perception still fresh (an empty set), the ball among a peer's spheres.
            ctrl.handle(
                now,
                Input::Obstacles(ObstacleSet {
                    source: Source::Perception,
                    stamp: now,
                    obstacles: heapless::Vec::new(),
                }),
            );
            Source::Peer(0)
        } else {
            Source::Perception
        };
        ctrl.handle(
            now,
            Input::Obstacles(ObstacleSet {
                source,
                stamp: now,
                obstacles: set,
            }),
        );
        let mut sg = Subgoal::at(k + 1, now, 0.5, BALL);
        if case != Case::NoTouch {
            sg.touch = Some(Touch {
                point: BALL,
                radius: 0.05,
            });
        }
        ctrl.handle(now, Input::Subgoal(sg));
        let read = mock_loop::read(&model, &mut kin, &mut hw, now);
        if read.is_ok() {
            for (i, sp) in model.spheres().iter().enumerate() {
                let c = ball.shape.surface_distance(&kin.spheres[i].p) - sp.radius;
                let min = if model.is_hand_sphere(i) {
                    &mut hand
                } else {
                    &mut body
                };
                *min = min.min(c);
            }
        }
        let cmd = ctrl.tick(now, read.as_ref().map_err(|k| *k));
        hw.write(now, &cmd).expect("the mock takes every command");
    }
    (hand, body)
}

#[test]
fn the_hand_reaches_the_ball_it_may_touch_nothing_else_does() {
    let (hand, body) = run(Case::Touch);
    eprintln!("touch: hand {hand:.4} m, other links {body:.4} m");
    assert!(hand < 0.0, "the hand did not reach the ball: {hand:.4} m");
    assert!(body > 0.0, "another link touched the ball: {body:.4} m");
}

#[test]
fn without_a_touch_or_from_a_peer_the_hand_stays_clear() {
    for case in [Case::NoTouch, Case::FromPeer] {
        let (hand, body) = run(case);
        let name = match case {
            Case::NoTouch => "no touch",
            Case::FromPeer => "the ball a peer's sphere",
            Case::Touch => unreachable!(),
        };
        eprintln!("{name}: hand {hand:.4} m, other links {body:.4} m");
        assert!(
            hand > 0.0 && body > 0.0,
            "{name}: touched, hand {hand:.4} m"
        );
    }
}
