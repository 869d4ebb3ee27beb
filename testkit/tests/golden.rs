//! Golden check against the reference fabrics package (fabrics 0.10.0): every sample's q̈
//! and every rollout, with the reference-compatible options.

// The controller's test helpers (repository paths, the deploy model), shared.
#[path = "../../controller/tests/common.rs"]
mod common;

use rgf_testkit::golden::{Golden, ROLLOUT_TOL, SAMPLE_TOL};

fn golden(name: &str) -> Golden {
    Golden::load(
        &common::testdata(&format!("golden/{name}")),
        &common::repo("deploy/dinova"),
    )
    .expect("golden file loads")
}

fn check(name: &str) {
    let g = golden(name);
    let rep = g.check().unwrap();
    assert_eq!(rep.samples, 300);
    assert_eq!(rep.failures, 0, "{name}: {rep:?}");
    assert!(rep.max_rel_err <= SAMPLE_TOL, "{name}: {rep:?}");
    // Our Cholesky solve lands on the reference's accurate LU solve, far below its pinv error.
    assert!(rep.max_rel_err_vs_lu <= 1e-11, "{name}: {rep:?}");
    assert_eq!(rep.rollouts_tracking, rep.rollouts, "{name}: {rep:?}");
    assert!(rep.rollout_max_q_err <= ROLLOUT_TOL, "{name}: {rep:?}");
}

#[test]
fn golden_free() {
    check("golden_free.json");
}

#[test]
fn golden_obst2() {
    check("golden_obst2.json");
}

#[test]
fn golden_obst5_orient() {
    check("golden_obst5_orient.json");
}

/// The reference zeroes q̈ when ‖q̈‖ > 1e6 (and < 1e-6). Those samples are states where
/// its own barrier output is huge; we reproduce the cut-off only in reference mode and
/// show here that the raw acceleration really was beyond it.
#[test]
fn reference_cutoff_is_reproduced_and_is_a_reference_defect() {
    let g = golden("golden_obst5_orient.json");
    let mut data = rgf_controller::fabrics::FabricData::new(&g.model);
    let mut seen = 0;
    for s in g.samples.iter().filter(|s| s.cutoff) {
        let ours = g.qdd(&mut data, s).unwrap();
        assert_eq!(
            ours.amax(),
            0.0,
            "reference mode reproduces the zeroed action"
        );
        assert!(
            data.root.qdd_raw.norm() > 1e6,
            "raw q̈ was beyond the cut-off"
        );
        seen += 1;
    }
    assert_eq!(seen, 4, "the file records 4 cut-off samples");
    // The stress rollout: the reference's self-collision leaf lets the tool into the
    // chassis sphere; the file says where, and we compare only up to there.
    let stress = g.rollouts.iter().find(|r| r.kind == "stress").unwrap();
    assert!(stress.compare_until < stress.steps);
}

#[test]
fn unknown_config_key_is_an_error() {
    let path = common::testdata("golden/golden_free.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc["config"]["collision_margin"] = serde_json::json!(0.1);
    let err = Golden::from_value(&doc, &common::repo("deploy/dinova")).unwrap_err();
    assert!(err.contains("config.collision_margin"), "{err}");
    doc["config"]
        .as_object_mut()
        .unwrap()
        .remove("collision_margin");
    doc["config"]["planner_parameters"]["collision_finsler"] =
        serde_json::json!("0.2/(x**1) * xdot**2");
    let err = Golden::from_value(&doc, &common::repo("deploy/dinova")).unwrap_err();
    assert!(err.contains("collision_finsler"), "{err}");
}

#[test]
fn wrong_urdf_is_refused_by_hash() {
    let path = common::testdata("golden/golden_free.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc["config"]["urdf_sha256"] = serde_json::json!("00");
    let err = Golden::from_value(&doc, &common::repo("deploy/dinova")).unwrap_err();
    assert!(err.contains("urdf_sha256"), "{err}");
}
