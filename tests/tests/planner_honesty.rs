//! `rgf-planner solve` tells the truth: a start in collision is reported as
//! `start_in_collision` with the link and obstacle (never "solved"), and a closed stdout
//! pipe (`| head -1`) ends the process cleanly instead of a panic.

use rgf_system_tests::{deployed_bin, repo, ScratchDeploy};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn planner() -> std::path::PathBuf {
    deployed_bin("rgf-planner", "rgf-planner")
}

fn solve(problem: &std::path::Path) -> (Option<i32>, Vec<serde_json::Value>, String) {
    let out = Command::new(planner())
        .args(["solve", "--problem"])
        .arg(problem)
        .output()
        .expect("run rgf-planner");
    let lines = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    (
        out.status.code(),
        lines,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_start_in_collision_is_reported_not_solved() {
    let original = repo("testdata/planner-set/dev/single_000.json");
    let (code, lines, err) = solve(&original);
    assert_eq!(code, Some(0), "{err}");
    // The unmodified problem is planned (solved with enough budget; the CLI's default budget
    // may end it as max_iterations in a debug build): waypoints, no start collision.
    assert_ne!(lines[0]["status"], "start_in_collision", "{}", lines[0]);
    assert_eq!(lines[0]["q"].as_array().unwrap().len(), 5, "{}", lines[0]);

    // A sphere where the chassis stands at q_0: before, this answered "solved", the base
    // jumping out between waypoints 0 and 1.
    let s = ScratchDeploy::new("start-collision");
    let mut p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&original).unwrap()).unwrap();
    let (x, y) = (
        p["q_start"][0].as_f64().unwrap(),
        p["q_start"][1].as_f64().unwrap(),
    );
    p["obstacles"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"center": [x, y, 0.3], "radius": 0.2}));
    let n = p["obstacles"].as_array().unwrap().len() - 1;
    let file = s.path("start_in_collision.json");
    std::fs::write(&file, p.to_string()).unwrap();
    let (code, lines, err) = solve(&file);
    println!("{}", lines[0]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(lines.len(), 1);
    let l = &lines[0];
    assert_eq!(l["status"], "start_in_collision", "{l}");
    assert_eq!(l["start_collision"]["link"], "chassis_link", "{l}");
    assert_eq!(l["start_collision"]["obstacle"], n, "{l}");
    assert!(
        l["start_collision"]["clearance_m"].as_f64().unwrap() < 0.0,
        "{l}"
    );
    assert!(err.contains("start in collision: chassis_link"), "{err}");
}

#[test]
fn a_closed_stdout_pipe_ends_cleanly() {
    // `rgf-planner solve --problem seq_00.json | head -1`: exit 101 with a panic before.
    let mut child = Command::new(planner())
        .args(["solve", "--problem"])
        .arg(repo("testdata/planner-set/dev/seq_00.json"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run rgf-planner");
    // Close the read end at once, before the first solve (about 0.4 s cold in a debug build)
    // has printed: every line then meets a closed pipe, as after `head -1` has exited.
    drop(child.stdout.take());
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no exit after the pipe closed"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(status.code(), Some(0), "{err}");
}
