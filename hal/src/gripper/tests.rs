//! Unit tests of the gripper driver logic.

use super::*;
use crate::time::SimClock;

const CLOSED: f64 = 0.81;

fn params() -> GripperParams {
    GripperParams::from_config(&crate::config::tests::deployed().gripper)
}

/// An active driver with one finger position received.
fn active() -> (KortexGripper, GripperLink, SimClock) {
    let (mut g, mut link) = KortexGripper::new(params());
    let mut clock = SimClock::default();
    g.configure(&mut clock).unwrap();
    link.push_event(GripperEvent::Position {
        stamp: clock.now(),
        position_rad: 0.0,
    });
    g.activate(&mut clock).unwrap();
    (g, link, clock)
}

fn goal(link: &mut GripperLink) -> (u32, f64) {
    match link.pop_request() {
        Some(GripperRequest::Goal {
            id, position_rad, ..
        }) => (id, position_rad),
        r => panic!("expected a goal, got {r:?}"),
    }
}

fn at(clock: &mut SimClock, link: &mut GripperLink, ms: u64, rad: f64) {
    clock.advance(Duration::from_millis(ms));
    link.push_event(GripperEvent::Position {
        stamp: clock.now(),
        position_rad: rad,
    });
}

const CLOSE: GripperCommand = GripperCommand {
    position: 1.0,
    max_effort: 0.5,
};

#[test]
fn lifecycle_transitions() {
    let (mut g, mut link) = KortexGripper::new(params());
    let mut clock = SimClock::default();
    let kind = |e: GripperError| e.kind();
    assert_eq!(g.read(clock.now()).map_err(kind), Err(ErrorKind::NotActive));
    assert_eq!(
        g.activate(&mut clock).map_err(kind),
        Err(ErrorKind::InvalidTransition)
    );
    g.configure(&mut clock).unwrap();
    assert_eq!(g.lifecycle_state(), LifecycleState::Inactive);
    assert_eq!(
        g.command(clock.now(), CLOSE).map_err(kind),
        Err(ErrorKind::NotActive)
    );
    // No finger position: activation times out (and stays Inactive).
    assert_eq!(
        g.activate(&mut clock).map_err(kind),
        Err(ErrorKind::Timeout)
    );
    assert!(clock.now().secs_since(Time::ZERO) >= 2.0);
    assert_eq!(g.lifecycle_state(), LifecycleState::Inactive);
    link.push_event(GripperEvent::Position {
        stamp: clock.now(),
        position_rad: 0.405,
    });
    g.activate(&mut clock).unwrap();
    assert_eq!(g.lifecycle_state(), LifecycleState::Active);
    let s = g.read(clock.now()).unwrap();
    assert!((s.position - 0.5).abs() < 1e-12 && !s.held && !s.moving);
    assert_eq!(link.pop_request(), None, "activation moves nothing");
    assert_eq!(
        g.configure(&mut clock).map_err(kind),
        Err(ErrorKind::InvalidTransition)
    );
    g.command(clock.now(), CLOSE).unwrap();
    let (id, _) = goal(&mut link);
    // Deactivate cancels the running goal (the controller holds the fingers).
    g.deactivate(&mut clock).unwrap();
    assert_eq!(link.pop_request(), Some(GripperRequest::Cancel { id }));
    assert_eq!(g.lifecycle_state(), LifecycleState::Inactive);
    g.shutdown(&mut clock).unwrap();
    assert_eq!(g.lifecycle_state(), LifecycleState::Finalized);
    assert_eq!(
        g.shutdown(&mut clock).map_err(kind),
        Err(ErrorKind::InvalidTransition)
    );
    assert_eq!(
        g.activate(&mut clock).map_err(kind),
        Err(ErrorKind::InvalidTransition)
    );
}

#[test]
fn closing_on_an_object_is_held_and_a_slip_releases_it() {
    let (mut g, mut link, mut clock) = active();
    g.command(clock.now(), CLOSE).unwrap();
    let (id, rad) = goal(&mut link);
    assert!((rad - CLOSED).abs() < 1e-12);
    // Repeating the command sends nothing.
    g.command(clock.now(), CLOSE).unwrap();
    assert_eq!(link.pop_request(), None);
    link.push_event(GripperEvent::Accepted { id });
    at(&mut clock, &mut link, 500, 0.3);
    let s = g.read(clock.now()).unwrap();
    assert!(s.moving && !s.held && s.target == 1.0);
    at(&mut clock, &mut link, 1000, 0.4);
    link.push_event(GripperEvent::Result {
        id,
        outcome: GoalOutcome::Succeeded,
        position_rad: 0.4,
        stalled: true,
        reached_goal: false,
    });
    let s = g.read(clock.now()).unwrap();
    assert!(s.held && !s.moving, "{s:?}");
    assert!((s.position - 0.4 / CLOSED).abs() < 1e-12);
    // Small creep is still held; closing slip_tolerance further is a slip.
    at(&mut clock, &mut link, 10, 0.4 + 0.02 * CLOSED);
    assert!(g.read(clock.now()).unwrap().held);
    at(&mut clock, &mut link, 10, 0.4 + 0.06 * CLOSED);
    assert!(!g.read(clock.now()).unwrap().held);
    assert_eq!(g.stats().slips, 1);
}

#[test]
fn closing_fully_or_opening_is_not_held() {
    let (mut g, mut link, mut clock) = active();
    g.command(clock.now(), CLOSE).unwrap();
    let (id, _) = goal(&mut link);
    link.push_event(GripperEvent::Accepted { id });
    at(&mut clock, &mut link, 1400, CLOSED);
    link.push_event(GripperEvent::Result {
        id,
        outcome: GoalOutcome::Succeeded,
        position_rad: CLOSED - 0.005,
        stalled: false,
        reached_goal: true,
    });
    let s = g.read(clock.now()).unwrap();
    assert!(!s.held && !s.moving, "{s:?}");
    // Stalled but within held_margin of the target: the fingers met, nothing between.
    let half = GripperCommand {
        position: 0.5,
        max_effort: 0.5,
    };
    g.command(clock.now(), half).unwrap();
    let (id, _) = goal(&mut link);
    link.push_event(GripperEvent::Accepted { id });
    link.push_event(GripperEvent::Result {
        id,
        outcome: GoalOutcome::Succeeded,
        position_rad: 0.5 * CLOSED + 0.01,
        stalled: true,
        reached_goal: false,
    });
    at(&mut clock, &mut link, 10, 0.5 * CLOSED + 0.01);
    assert!(!g.read(clock.now()).unwrap().held);
}

#[test]
fn opening_releases_a_held_object() {
    let (mut g, mut link, mut clock) = active();
    g.command(clock.now(), CLOSE).unwrap();
    let (id, _) = goal(&mut link);
    link.push_event(GripperEvent::Accepted { id });
    link.push_event(GripperEvent::Result {
        id,
        outcome: GoalOutcome::Succeeded,
        position_rad: 0.4,
        stalled: true,
        reached_goal: false,
    });
    at(&mut clock, &mut link, 10, 0.4);
    assert!(g.read(clock.now()).unwrap().held);
    g.command(
        clock.now(),
        GripperCommand {
            position: 0.0,
            max_effort: 0.5,
        },
    )
    .unwrap();
    assert!(!g.read(clock.now()).unwrap().held);
}

#[test]
fn bad_commands_send_nothing() {
    let (mut g, mut link, clock) = active();
    for (p, e) in [
        (1.5, 0.5),
        (-0.1, 0.5),
        (f64::NAN, 0.5),
        (0.5, 2.0),
        (0.5, f64::INFINITY),
    ] {
        let r = g.command(
            clock.now(),
            GripperCommand {
                position: p,
                max_effort: e,
            },
        );
        assert_eq!(
            r.map_err(|e| e.kind()),
            Err(ErrorKind::OutOfRange),
            "{p} {e}"
        );
    }
    assert_eq!(link.pop_request(), None);
    assert!(
        g.latched_fault().is_none(),
        "a refused command is not a fault"
    );
}

#[test]
fn an_aborted_goal_is_a_fault_that_drops_the_object() {
    let (mut g, mut link, mut clock) = active();
    g.command(clock.now(), CLOSE).unwrap();
    let (id, _) = goal(&mut link);
    link.push_event(GripperEvent::Accepted { id });
    link.push_event(GripperEvent::Result {
        id,
        outcome: GoalOutcome::Succeeded,
        position_rad: 0.4,
        stalled: true,
        reached_goal: false,
    });
    at(&mut clock, &mut link, 10, 0.4);
    assert!(g.read(clock.now()).unwrap().held);
    // Squeeze harder: a new goal; the server aborts it.
    g.command(
        clock.now(),
        GripperCommand {
            position: 1.0,
            max_effort: 1.0,
        },
    )
    .unwrap();
    let (id2, _) = goal(&mut link);
    link.push_event(GripperEvent::Accepted { id: id2 });
    link.push_event(GripperEvent::Result {
        id: id2,
        outcome: GoalOutcome::Aborted,
        position_rad: 0.4,
        stalled: false,
        reached_goal: false,
    });
    let e = g.read(clock.now()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::DeviceFault);
    assert!(
        matches!(e, GripperError::Aborted { id, .. } if id == id2),
        "{e}"
    );
    // Latched: commands and reads fail until a deactivate/activate cycle.
    assert_eq!(g.command(clock.now(), CLOSE).unwrap_err(), e);
    at(&mut clock, &mut link, 10, 0.4);
    assert_eq!(g.read(clock.now()).unwrap_err(), e);
    g.deactivate(&mut clock).unwrap();
    g.activate(&mut clock).unwrap();
    let s = g.read(clock.now()).unwrap();
    assert!(!s.held, "held is unknown after a fault: {s:?}");
}

#[test]
fn rejected_preempted_and_stale_results() {
    let (mut g, mut link, mut clock) = active();
    g.command(clock.now(), CLOSE).unwrap();
    let (id1, _) = goal(&mut link);
    let open = GripperCommand {
        position: 0.0,
        max_effort: 0.5,
    };
    g.command(clock.now(), open).unwrap();
    let (id2, _) = goal(&mut link);
    // The server cancels the older goal when the newer one arrives: not a fault.
    link.push_event(GripperEvent::Result {
        id: id1,
        outcome: GoalOutcome::Canceled,
        position_rad: 0.1,
        stalled: false,
        reached_goal: false,
    });
    link.push_event(GripperEvent::Accepted { id: id2 });
    at(&mut clock, &mut link, 10, 0.1);
    assert!(g.read(clock.now()).is_ok());
    assert_eq!(g.stats().stale_results, 1);
    // Our current goal canceled by someone else is a fault.
    link.push_event(GripperEvent::Result {
        id: id2,
        outcome: GoalOutcome::Canceled,
        position_rad: 0.1,
        stalled: false,
        reached_goal: false,
    });
    assert_eq!(
        g.read(clock.now()).unwrap_err(),
        GripperError::Preempted { id: id2 }
    );
    g.deactivate(&mut clock).unwrap();
    g.activate(&mut clock).unwrap();
    g.command(clock.now(), CLOSE).unwrap();
    let (id3, _) = goal(&mut link);
    link.push_event(GripperEvent::Rejected { id: id3 });
    let e = g.read(clock.now()).unwrap_err();
    assert_eq!(e, GripperError::Rejected { id: id3 });
    assert_eq!(e.kind(), ErrorKind::DeviceFault);
}

#[test]
fn timeouts_no_server_slow_goal_stale_state() {
    let p = params();
    let (mut g, mut link, mut clock) = active();
    g.command(clock.now(), CLOSE).unwrap();
    let (id, _) = goal(&mut link);
    // Positions keep coming, but nobody answers the goal.
    for _ in 0..(p.accept_timeout.as_millis() / 10) {
        at(&mut clock, &mut link, 10, 0.0);
        assert!(g.read(clock.now()).is_ok());
    }
    at(&mut clock, &mut link, 20, 0.0);
    let e = g.read(clock.now()).unwrap_err();
    assert!(
        matches!(
            e,
            GripperError::Timeout {
                what: GripperTimeout::Accept,
                ..
            }
        ),
        "{e}"
    );
    // The fault cancels the goal at the server.
    assert_eq!(link.pop_request(), Some(GripperRequest::Cancel { id }));

    g.deactivate(&mut clock).unwrap();
    g.activate(&mut clock).unwrap();
    g.command(clock.now(), CLOSE).unwrap();
    let (id, _) = goal(&mut link);
    link.push_event(GripperEvent::Accepted { id });
    let t0 = clock.now();
    let e = loop {
        at(&mut clock, &mut link, 10, 0.2);
        if let Err(e) = g.read(clock.now()) {
            break e;
        }
    };
    let waited = clock.now().secs_since(t0);
    assert!(
        matches!(
            e,
            GripperError::Timeout {
                what: GripperTimeout::Goal,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        (waited - p.goal_timeout.as_secs_f64()).abs() < 0.02,
        "{waited}"
    );

    g.deactivate(&mut clock).unwrap();
    g.activate(&mut clock).unwrap();
    at(&mut clock, &mut link, 10, 0.2);
    assert!(g.read(clock.now()).is_ok());
    clock.advance(p.state_timeout + Duration::from_millis(10));
    let e = g.read(clock.now()).unwrap_err();
    assert!(
        matches!(
            e,
            GripperError::Timeout {
                what: GripperTimeout::State,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.kind(), ErrorKind::Timeout);
}
