//! Every kind of broken robot config is refused with a message naming file and field.

mod common;

use rgf_controller::config::RobotConfig;
use rgf_controller::model::{Model, ModelError};

fn urdf() -> String {
    std::fs::read_to_string(common::repo("deploy/dinova/dingo_kinova.urdf")).unwrap()
}

fn config() -> RobotConfig {
    RobotConfig::load(&common::repo("deploy/dinova/robot.toml")).unwrap()
}

fn build9(urdf: &str, cfg: &RobotConfig) -> Result<Model<9>, ModelError> {
    Model::<9>::from_urdf_str(urdf, "robot.urdf", cfg, "robot.toml")
}

fn err9(urdf: &str, cfg: &RobotConfig) -> String {
    build9(urdf, cfg).expect_err("must be refused").to_string()
}

fn assert_has(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "message {msg:?} lacks {p:?}");
    }
}

#[test]
fn deploy_config_builds() {
    let m = build9(&urdf(), &config()).unwrap();
    assert_eq!(m.spheres().len(), 31);
    assert_eq!(m.self_pairs().len(), 246);
    assert_eq!(m.frames()[m.ee_frame()].name, "tool_frame");
}

#[test]
fn missing_link() {
    let mut cfg = config();
    cfg.spheres[3].link = "elbow_link".into();
    assert_has(
        &err9(&urdf(), &cfg),
        &["robot.toml", "sphere[3].link", "elbow_link"],
    );
    let mut cfg = config();
    cfg.model.end_effector = "nope".into();
    assert_has(
        &err9(&urdf(), &cfg),
        &["robot.toml", "model.end_effector", "nope"],
    );
}

#[test]
fn missing_joint() {
    let mut cfg = config();
    cfg.model.joints[4] = "joint_7".into();
    assert_has(
        &err9(&urdf(), &cfg),
        &["robot.toml", "model.joints[4]", "joint_7"],
    );
}

#[test]
fn wrong_dof_count() {
    let msg = Model::<7>::from_urdf_str(&urdf(), "robot.urdf", &config(), "robot.toml")
        .unwrap_err()
        .to_string();
    assert_has(&msg, &["robot.toml", "model.joints", "9", "7"]);
}

#[test]
fn lower_not_below_upper() {
    let u = urdf().replace(
        r#"<limit lower="-2.6197" upper="2.6197" effort="14""#,
        r#"<limit lower="2.6197" upper="2.6197" effort="14""#,
    );
    assert_has(&err9(&u, &config()), &["robot.urdf", "joint_2", "lower"]);
}

#[test]
fn non_finite_numbers() {
    let mut cfg = config();
    cfg.spheres[0].radius = f64::NAN;
    assert_has(&err9(&urdf(), &cfg), &["robot.toml", "sphere[0].radius"]);
    let mut cfg = config();
    cfg.spheres[2].center[1] = f64::INFINITY;
    assert_has(&err9(&urdf(), &cfg), &["robot.toml", "sphere[2].center"]);
    let mut cfg = config();
    cfg.limits.acceleration[5] = f64::NAN;
    assert_has(
        &err9(&urdf(), &cfg),
        &["robot.toml", "limits.acceleration[5]"],
    );
    let u = urdf().replace(r#"<origin xyz="0 0.28 0""#, r#"<origin xyz="0 nan 0""#);
    assert_has(
        &err9(&u, &config()),
        &["robot.urdf", "joint_3", "non-finite"],
    );
}

#[test]
fn sphere_on_unknown_link() {
    let text = std::fs::read_to_string(common::repo("deploy/dinova/robot.toml")).unwrap();
    let text = text.replacen(r#"link = "arm_link""#, r#"link = "arm_lnk""#, 1);
    let cfg = RobotConfig::from_toml_str(&text, "robot.toml").unwrap();
    assert_has(&err9(&urdf(), &cfg), &["robot.toml", "sphere[", "arm_lnk"]);
}

#[test]
fn too_many_spheres() {
    let mut cfg = config();
    let extra = cfg.spheres[0].clone();
    while cfg.spheres.len() <= rgf_controller::model::MAX_SPHERES {
        cfg.spheres.push(extra.clone());
    }
    assert_has(&err9(&urdf(), &cfg), &["robot.toml", "sphere", "capacity"]);
}

#[test]
fn too_many_pairs() {
    let mut cfg = config();
    // chassis (8) x gripper (7) = 56 sphere pairs each; five copies exceed 256.
    for _ in 0..5 {
        cfg.self_collision
            .pairs
            .push(["chassis_link".into(), "gripper_base_link".into()]);
    }
    assert_has(
        &err9(&urdf(), &cfg),
        &["robot.toml", "self_collision.pairs", "capacity"],
    );
}

#[test]
fn branch_not_covered() {
    // A movable joint on the chain to a used link but not listed as a DoF.
    let u = urdf().replacen(
        r#"<joint name="tool_frame_joint" type="fixed">"#,
        r#"<joint name="tool_frame_joint" type="revolute"><limit lower="-1" upper="1" effort="1" velocity="1"/>"#,
        1,
    );
    assert_has(
        &err9(&u, &config()),
        &[
            "robot.toml",
            "model.end_effector",
            "tool_frame_joint",
            "model.joints",
        ],
    );
    // A listed DoF on no used chain: a tenth joint driving a link nothing uses.
    let u = urdf().replacen(
        "<link name=\"tool_frame\"/>",
        r#"<link name="tool_frame"/><link name="spare"/>
        <joint name="joint_7" type="revolute"><parent link="end_effector_link"/><child link="spare"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
        1,
    );
    let mut cfg = config();
    cfg.model.joints.push("joint_7".into());
    cfg.limits.acceleration.push(1.0);
    let msg = Model::<10>::from_urdf_str(&u, "robot.urdf", &cfg, "robot.toml")
        .unwrap_err()
        .to_string();
    assert_has(
        &msg,
        &["robot.toml", "model.joints[9]", "joint_7", "no chain"],
    );
}

#[test]
fn config_file_errors_name_the_file() {
    let msg = Model::<9>::load(std::path::Path::new("/nonexistent/robot.toml"))
        .unwrap_err()
        .to_string();
    assert_has(&msg, &["/nonexistent/robot.toml"]);
    let msg = RobotConfig::from_toml_str("[model]\nurdf = 3\n", "bad.toml")
        .unwrap_err()
        .to_string();
    assert_has(&msg, &["bad.toml", "urdf"]);
}

/// Bad values come all at once: two bad spheres and a bad acceleration are three errors,
/// each with its file and field, as `check-config` prints them (not the first only).
#[test]
fn every_bad_value_is_reported() {
    let mut cfg = config();
    cfg.spheres[0].radius = -1.0;
    cfg.spheres[3].radius = 9.0;
    cfg.limits.acceleration[4] = f64::NAN;
    let e = build9(&urdf(), &cfg).expect_err("must be refused");
    let all: Vec<String> = e
        .into_config_errors()
        .iter()
        .map(|c| c.to_string())
        .collect();
    assert_eq!(all.len(), 3, "{all:#?}");
    assert_has(
        &all.join("\n"),
        &[
            "sphere[0].radius",
            "sphere[3].radius",
            "limits.acceleration[4]",
        ],
    );
    assert!(all.iter().all(|m| m.contains("robot.toml")), "{all:#?}");
    // One bad value is still its own error (not a list of one).
    let mut cfg = config();
    cfg.spheres[2].radius = 0.0;
    assert!(matches!(
        build9(&urdf(), &cfg),
        Err(ModelError::Invalid { .. })
    ));
}
