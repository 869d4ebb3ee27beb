//! The `rgf-grasp-problem/1` file format (strict) and the `rgf-grasp-solution/1` line.
//!
//! Unknown fields are errors naming the field; the informational `meta` object is ignored.
//! Defaults follow the shared format description: `ee_frame` "tool_frame", axes "x"/"z",
//! `align_tolerance` 0.01, `position_tolerance` 0, `clearance_tolerance` 0.01, no obstacles.

use serde::{Deserialize, Serialize};

/// Format tag of problem files.
pub const PROBLEM_FORMAT: &str = "rgf-grasp-problem/1";
/// Format tag of solution lines.
pub const SOLUTION_FORMAT: &str = "rgf-grasp-solution/1";
/// Largest number of obstacle spheres a problem may carry.
pub const MAX_OBSTACLES: usize = 16;

/// A frame axis name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AxisName {
    /// Frame x axis.
    X,
    /// Frame y axis.
    Y,
    /// Frame z axis.
    Z,
}

impl AxisName {
    /// Column index of the axis in a rotation matrix.
    pub fn index(self) -> usize {
        match self {
            AxisName::X => 0,
            AxisName::Y => 1,
            AxisName::Z => 2,
        }
    }
}

fn default_ee() -> String {
    "tool_frame".into()
}
fn default_x() -> AxisName {
    AxisName::X
}
fn default_z() -> AxisName {
    AxisName::Z
}
fn default_tol() -> f64 {
    0.01
}

/// Grasp candidate: the pose p⁻ and the tolerances of the grasp constraint.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Grasp {
    /// Grasp point (world, m).
    pub position: [f64; 3],
    /// Candidate orientation, quaternion x, y, z, w.
    pub orientation: [f64; 4],
    /// EE axis that must align with the candidate's same-named axis.
    #[serde(default = "default_x")]
    pub align_axis: AxisName,
    /// Approach axis, whose angle to the candidate's is bounded by `angle`.
    #[serde(default = "default_z")]
    pub approach_axis: AxisName,
    /// Approach-angle interval [θ_min, θ_max] (rad).
    pub angle: [f64; 2],
    /// Alignment tolerance (rad).
    #[serde(default = "default_tol")]
    pub align_tolerance: f64,
    /// Position tolerance per coordinate (m).
    #[serde(default)]
    pub position_tolerance: f64,
}

/// A link whose frame origin must keep clear of the obstacles.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionLink {
    /// URDF link name.
    pub link: String,
    /// Sphere radius (m).
    pub radius: f64,
}

/// An obstacle sphere.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre (world, m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
}

/// One grasp NLP instance.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// Must be `rgf-grasp-problem/1`.
    pub format: String,
    /// Number of waypoints N ≥ 3 (q_0 … q_{N−1}).
    pub waypoints: usize,
    /// Current configuration, q_0.
    pub q_start: [f64; 9],
    /// End-effector frame.
    #[serde(default = "default_ee")]
    pub ee_frame: String,
    /// Grasp candidate.
    pub grasp: Grasp,
    /// Links kept clear of obstacles at waypoints 1..N−1.
    #[serde(default)]
    pub collision_links: Vec<CollisionLink>,
    /// Obstacle spheres (≤ 16).
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// Extra clearance (m).
    #[serde(default = "default_tol")]
    pub clearance_tolerance: f64,
    /// Informational, ignored.
    #[serde(default, skip_serializing)]
    pub meta: Option<serde::de::IgnoredAny>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SequenceFile {
    format: String,
    sequence: Vec<serde_json::Value>,
    #[serde(default)]
    #[allow(dead_code)]
    meta: Option<serde::de::IgnoredAny>,
}

/// A problem-file error, naming the field (and the sequence step) that broke it.
#[derive(Debug, thiserror::Error)]
#[error("{context}{msg}")]
pub struct ProblemError {
    context: String,
    msg: String,
}

impl ProblemError {
    fn new(context: &str, msg: impl Into<String>) -> Self {
        Self {
            context: context.to_string(),
            msg: msg.into(),
        }
    }
}

fn finite(ctx: &str, name: &str, v: &[f64]) -> Result<(), ProblemError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ProblemError::new(
            ctx,
            format!("field `{name}`: non-finite number"),
        ))
    }
}

impl Problem {
    /// Checks the values (the types are checked by parsing).
    pub fn validate(&self, ctx: &str) -> Result<(), ProblemError> {
        let e = |m: String| Err(ProblemError::new(ctx, m));
        if self.format != PROBLEM_FORMAT {
            return e(format!(
                "field `format`: expected \"{PROBLEM_FORMAT}\", found \"{}\"",
                self.format
            ));
        }
        if self.waypoints < 3 {
            return e(format!(
                "field `waypoints`: must be >= 3, found {}",
                self.waypoints
            ));
        }
        if self.waypoints > 64 {
            return e(format!(
                "field `waypoints`: at most 64 supported, found {}",
                self.waypoints
            ));
        }
        finite(ctx, "q_start", &self.q_start)?;
        let g = &self.grasp;
        finite(ctx, "grasp.position", &g.position)?;
        finite(ctx, "grasp.orientation", &g.orientation)?;
        finite(ctx, "grasp.angle", &g.angle)?;
        finite(ctx, "grasp.align_tolerance", &[g.align_tolerance])?;
        finite(ctx, "grasp.position_tolerance", &[g.position_tolerance])?;
        finite(ctx, "clearance_tolerance", &[self.clearance_tolerance])?;
        if g.orientation.iter().map(|x| x * x).sum::<f64>() < 1e-12 {
            return e("field `grasp.orientation`: zero quaternion".into());
        }
        if g.align_axis == g.approach_axis {
            return e("fields `grasp.align_axis`/`grasp.approach_axis`: must differ".into());
        }
        let [a0, a1] = g.angle;
        if !(0.0..=std::f64::consts::PI).contains(&a0) || !(a0..=std::f64::consts::PI).contains(&a1)
        {
            return e(format!(
                "field `grasp.angle`: need 0 <= min <= max <= pi, found [{a0}, {a1}]"
            ));
        }
        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&g.align_tolerance) {
            return e("field `grasp.align_tolerance`: must be in [0, pi/2)".into());
        }
        if g.position_tolerance < 0.0 {
            return e("field `grasp.position_tolerance`: must be >= 0".into());
        }
        if self.clearance_tolerance < 0.0 {
            return e("field `clearance_tolerance`: must be >= 0".into());
        }
        if self.obstacles.len() > MAX_OBSTACLES {
            return e(format!(
                "field `obstacles`: at most {MAX_OBSTACLES}, found {}",
                self.obstacles.len()
            ));
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            finite(ctx, &format!("obstacles[{i}].center"), &o.center)?;
            if !(o.radius.is_finite() && o.radius >= 0.0) {
                return e(format!(
                    "field `obstacles[{i}].radius`: must be finite and >= 0"
                ));
            }
        }
        for (i, c) in self.collision_links.iter().enumerate() {
            if !(c.radius.is_finite() && c.radius >= 0.0) {
                return e(format!(
                    "field `collision_links[{i}].radius`: must be finite and >= 0"
                ));
            }
        }
        Ok(())
    }
}

/// Parses a problem file: one problem, or `{"format", "sequence": [...]}`.
/// Returns the problems in order and whether the file was a sequence.
pub fn parse_problems(text: &str) -> Result<(Vec<Problem>, bool), ProblemError> {
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| ProblemError::new("", format!("malformed JSON: {e}")))?;
    let is_seq = v.as_object().is_some_and(|o| o.contains_key("sequence"));
    if is_seq {
        let s: SequenceFile =
            serde_json::from_value(v).map_err(|e| ProblemError::new("", e.to_string()))?;
        if s.format != PROBLEM_FORMAT {
            return Err(ProblemError::new(
                "",
                format!(
                    "field `format`: expected \"{PROBLEM_FORMAT}\", found \"{}\"",
                    s.format
                ),
            ));
        }
        let mut out = Vec::with_capacity(s.sequence.len());
        for (i, p) in s.sequence.into_iter().enumerate() {
            let ctx = format!("sequence[{i}]: ");
            let p: Problem =
                serde_json::from_value(p).map_err(|e| ProblemError::new(&ctx, e.to_string()))?;
            p.validate(&ctx)?;
            out.push(p);
        }
        Ok((out, true))
    } else {
        let p: Problem =
            serde_json::from_value(v).map_err(|e| ProblemError::new("", e.to_string()))?;
        p.validate("")?;
        Ok((vec![p], false))
    }
}

/// Outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Converged: feasible (max violation ≤ tolerance) and stationary.
    Solved,
    /// No feasible point found: converged to a minimizer of the constraint violation.
    Infeasible,
    /// Iteration or time budget exhausted.
    MaxIterations,
    /// Bad input (unknown frame, ...).
    Error,
    /// The start q_0 overlaps an obstacle: not solved (the NLP would jump out of it between
    /// waypoints 0 and 1); `start_collision` in the line names the link and the obstacle.
    StartInCollision,
}

/// One `rgf-grasp-solution/1` line.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SolutionLine {
    /// `rgf-grasp-solution/1`.
    pub format: String,
    /// Outcome.
    pub status: Status,
    /// Waypoints q_0..q_{N−1}.
    pub q: Vec<[f64; 9]>,
    /// Cost at `q`.
    pub objective: f64,
    /// Max violation recomputed from `q`.
    pub max_violation: f64,
    /// Wall time of this problem's solve (µs).
    pub solve_time_us: u64,
    /// SQP iterations (all starts).
    pub iterations: u32,
    /// With `start_in_collision`: the link, the obstacle and the overlap.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_collision: Option<crate::start_check::StartCollision>,
}

impl SolutionLine {
    /// The line for a problem whose start is in collision: no waypoints, the overlap as the
    /// violation.
    pub fn start_in_collision(c: crate::start_check::StartCollision) -> Self {
        Self {
            format: SOLUTION_FORMAT.into(),
            status: Status::StartInCollision,
            q: Vec::new(),
            objective: 0.0,
            max_violation: -c.clearance_m,
            solve_time_us: 0,
            iterations: 0,
            start_collision: Some(c),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEV: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../testdata/planner-set/dev");

    fn base() -> serde_json::Value {
        serde_json::json!({
            "format": "rgf-grasp-problem/1", "waypoints": 5, "q_start": [0,0,0,0,0,0,0,0,0],
            "grasp": {"position": [1.2, 0.3, 0.72], "orientation": [0, 0.7, 0, 0.7],
                      "align_axis": "x", "approach_axis": "z", "angle": [0.0, 1.5]},
            "collision_links": [{"link": "chassis_link", "radius": 0.6}],
            "obstacles": [{"center": [1.5, 0.9, 0.3], "radius": 0.7}],
            "meta": {"anything": [1, 2, {"x": null}]}
        })
    }

    #[test]
    fn parses_minimal_and_ignores_meta() {
        let (p, seq) = parse_problems(&base().to_string()).unwrap();
        assert!(!seq);
        assert_eq!(p[0].ee_frame, "tool_frame");
        assert_eq!(p[0].clearance_tolerance, 0.01);
    }

    #[test]
    fn unknown_fields_are_named() {
        let mut v = base();
        v["colision_links"] = serde_json::json!([]);
        let e = parse_problems(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("colision_links"), "{e}");
        let mut v = base();
        v["grasp"]["angel"] = serde_json::json!([0, 1]);
        let e = parse_problems(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("angel"), "{e}");
        let mut v = base();
        v["obstacles"][0]["radus"] = serde_json::json!(1);
        let e = parse_problems(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("radus"), "{e}");
        let seq = serde_json::json!({"format": PROBLEM_FORMAT, "sequence": [base(), {"bogus": 1}]});
        let e = parse_problems(&seq.to_string()).unwrap_err().to_string();
        assert!(e.contains("sequence[1]") && e.contains("bogus"), "{e}");
    }

    #[test]
    fn malformed_values_are_named() {
        let mut v = base();
        v["q_start"] = serde_json::json!([0, 0, 0]);
        assert!(parse_problems(&v.to_string()).is_err());
        let mut v = base();
        v["waypoints"] = serde_json::json!(2);
        assert!(parse_problems(&v.to_string())
            .unwrap_err()
            .to_string()
            .contains("waypoints"));
        let mut v = base();
        v["format"] = serde_json::json!("rgf-grasp-problem/2");
        assert!(parse_problems(&v.to_string())
            .unwrap_err()
            .to_string()
            .contains("format"));
        let mut v = base();
        v["grasp"]["align_axis"] = serde_json::json!("w");
        assert!(parse_problems(&v.to_string()).is_err());
        let mut v = base();
        v["obstacles"] = serde_json::json!(vec![
            serde_json::json!({"center": [0,0,0], "radius": 0.1});
            17
        ]);
        assert!(parse_problems(&v.to_string())
            .unwrap_err()
            .to_string()
            .contains("obstacles"));
    }

    #[test]
    fn parses_dev_files() {
        let (p, seq) =
            parse_problems(&std::fs::read_to_string(format!("{DEV}/seq_00.json")).unwrap())
                .unwrap();
        assert!(seq && p.len() == 20);
        let (p, _) =
            parse_problems(&std::fs::read_to_string(format!("{DEV}/single_000.json")).unwrap())
                .unwrap();
        assert_eq!(p[0].waypoints, 5);
    }
}
