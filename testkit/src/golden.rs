//! Golden check against the reference fabrics package: reads a `rgf-fabrics-golden/1` file,
//! rebuilds the same fabric (reference-compatible parameters, spheres at link origins),
//! and compares q̈ on every sample and along every rollout.
//!
//! Strict: an unknown configuration key, a parameter expression other than the
//! reference's, or a URDF whose sha256 differs from the recorded one is an error, so a
//! file is never half-understood.
//!
//! Why over 600 lines: one file format — its strict reading, the fabric it rebuilds and the
//! comparison — kept together (moved as is from the controller crate).

use nalgebra::{SVector, Vector3};
use rgf_controller::config::{
    LimitsSection, ModelSection, RobotConfig, SelfCollisionSection, SphereConfig,
};
use rgf_controller::fabrics::{
    AttractorTask, Fabric, FabricData, FabricParams, Goal, Obstacle, Shape, State, TaskMap,
};
use rgf_controller::model::Model;
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::path::Path;

type V9 = SVector<f64, 9>;

/// Configuration keys a golden file may carry. Informational keys are accepted but not
/// interpreted; keys that change the fabric are interpreted and checked.
const KNOWN_KEYS: &[&str] = &[
    "name",
    "urdf_file",
    "urdf_sha256",
    "fk",
    "dof",
    "joint_order",
    "end_effector_frame",
    "joint_limits",
    "joint_limits_source",
    "collision_links",
    "collision_radii",
    "collision_sphere_center",
    "self_collision_pairs",
    "self_collision_pairs_semantics",
    "number_obstacles",
    "obstacle_type",
    "goal_composition",
    "goal_note",
    "goal_runtime",
    "planner_parameters",
    "planner_parameters_note",
    "concretize_mode",
    "post_processing",
    "eps",
    "conventions",
    "sampling",
    "versions",
    "leaves",
    "function_inputs",
    "n_sx_instructions",
];

/// The reference's default expressions (fabrics 0.10.0), which [`FabricParams::reference`]
/// implements. Compared with all white space removed.
const REFERENCE_EXPRESSIONS: &[(&str, &str)] = &[
    ("forcing_type", "speed-controlled"),
    ("base_energy", "0.5 * 0.2 * ca.dot(xdot, xdot)"),
    ("collision_geometry", "-0.5 / (x ** 5) * (-0.5 * (ca.sign(xdot) - 1)) * xdot ** 2"),
    ("collision_finsler", "0.1/(x**1) * xdot**2"),
    ("limit_geometry", "-0.1 / (x ** 1) * xdot ** 2"),
    ("limit_finsler", "0.1/(x**1) * (-0.5 * (ca.sign(xdot) - 1)) * xdot**2"),
    ("self_collision_geometry", "-0.5 / (x ** 1) * (-0.5 * (ca.sign(xdot) - 1)) * xdot ** 2"),
    ("self_collision_finsler", "0.1/(x**1) * xdot**2"),
    ("geometry_plane_constraint", "-0.5 / (x ** 5) * (-0.5 * (ca.sign(xdot) - 1)) * xdot ** 2"),
    ("finsler_plane_constraint", "0.1/(x**1) * xdot**2"),
    ("attractor_potential", "5.0 * (ca.norm_2(x) + 1 / 10 * ca.log(1 + ca.exp(-2 * 10 * ca.norm_2(x))))"),
    ("attractor_metric", "((2.0 - 0.3) * ca.exp(-1 * (0.75 * ca.norm_2(x))**2) + 0.3) * ca.SX(np.identity(x.size()[0]))"),
    ("damper_beta", "0.5 * (ca.tanh(-0.5 * (ca.norm_2(x) - 0.02)) + 1) * 6.5 + 0.01 + ca.fmax(0, sym('a_ex') - sym('a_le'))"),
    ("damper_eta", "0.5 * (ca.tanh(-0.9 * (1 - 1/2) * ca.dot(xdot, xdot) - 0.5) + 1)"),
];

/// A golden file rebuilt as our fabric.
#[derive(Debug)]
pub struct Golden {
    /// The file's `config.name`.
    pub name: String,
    /// The model with the reference's link-origin spheres.
    pub model: Model<9>,
    /// The fabric with reference-compatible parameters.
    pub fabric: Fabric,
    /// Goal tasks; task 0's target is replaced per sample.
    pub goal: Goal,
    /// Samples.
    pub samples: Vec<Sample>,
    /// Rollouts.
    pub rollouts: Vec<Rollout>,
}

/// One sampled state with the reference's answer.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Joint positions.
    pub q: V9,
    /// Joint velocities.
    pub qd: V9,
    /// Primary goal (tool_frame world position).
    pub goal: Vector3<f64>,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// The reference's q̈ (after its cut-off).
    pub qdd: V9,
    /// The reference's accurate-solve q̈ (before the cut-off).
    pub qdd_lu: V9,
    /// Whether the reference cut the output off.
    pub cutoff: bool,
}

/// One closed-loop rollout.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// Rollout id.
    pub id: u64,
    /// `regular` or `stress`.
    pub kind: String,
    /// Initial positions.
    pub q0: V9,
    /// Initial velocities.
    pub qd0: V9,
    /// Goal.
    pub goal: Vector3<f64>,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Euler step (s).
    pub dt: f64,
    /// Steps.
    pub steps: usize,
    /// Compare only records up to this step (the reference misbehaves afterwards).
    pub compare_until: usize,
    /// Recorded (step, q, q̇).
    pub records: Vec<(usize, V9, V9)>,
}

/// Result of comparing one golden file.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Report {
    /// Samples compared.
    pub samples: usize,
    /// max over samples of max_i |q̈ − q̈_ref| / max(1, max_i |q̈_ref|).
    pub max_rel_err: f64,
    /// max over samples of max_i |q̈ − q̈_ref|.
    pub max_abs_err: f64,
    /// Samples beyond the tolerance.
    pub failures: usize,
    /// Same relative error against the reference's accurate (LU) solve.
    pub max_rel_err_vs_lu: f64,
    /// Samples where the reference cut q̈ off (|q̈| > 1e6 or < 1e-6).
    pub reference_cutoffs: usize,
    /// Rollouts compared.
    pub rollouts: usize,
    /// max over compared rollout records of max_i |q − q_ref|.
    pub rollout_max_q_err: f64,
    /// Rollouts whose compared records stayed within the rollout tolerance.
    pub rollouts_tracking: usize,
}

/// Tolerance on q̈ per sample, relative to max(1, max |q̈_ref|).
pub const SAMPLE_TOL: f64 = 1e-6;
/// Tolerance on q along a rollout (rad or m).
pub const ROLLOUT_TOL: f64 = 1e-6;

fn err(msg: impl Into<String>) -> String {
    msg.into()
}

fn f64_of(v: &Value, what: &str) -> Result<f64, String> {
    v.as_f64()
        .ok_or_else(|| err(format!("{what}: expected a number")))
}

fn vec_of(v: &Value, what: &str) -> Result<Vec<f64>, String> {
    v.as_array()
        .ok_or_else(|| err(format!("{what}: expected an array")))?
        .iter()
        .enumerate()
        .map(|(i, x)| f64_of(x, &format!("{what}[{i}]")))
        .collect()
}

fn v9_of(v: &Value, what: &str) -> Result<V9, String> {
    let x = vec_of(v, what)?;
    if x.len() != 9 {
        return Err(format!("{what}: expected 9 numbers, got {}", x.len()));
    }
    Ok(V9::from_column_slice(&x))
}

fn v3_of(v: &Value, what: &str) -> Result<Vector3<f64>, String> {
    let x = vec_of(v, what)?;
    if x.len() != 3 {
        return Err(format!("{what}: expected 3 numbers, got {}", x.len()));
    }
    Ok(Vector3::new(x[0], x[1], x[2]))
}

fn str_of<'a>(v: &'a Value, what: &str) -> Result<&'a str, String> {
    v.as_str()
        .ok_or_else(|| err(format!("{what}: expected a string")))
}

fn obstacles_of(v: &Value, what: &str) -> Result<Vec<Obstacle>, String> {
    let arr = v
        .as_array()
        .ok_or_else(|| err(format!("{what}: expected an array")))?;
    arr.iter()
        .enumerate()
        .map(|(i, o)| {
            Ok(Obstacle::fixed(Shape::Sphere {
                center: v3_of(&o["center"], &format!("{what}[{i}].center"))?,
                radius: f64_of(&o["radius"], &format!("{what}[{i}].radius"))?,
            }))
        })
        .collect()
}

impl Golden {
    /// Loads a golden file; `urdf_dir` holds the URDF it names.
    pub fn load(path: &Path, urdf_dir: &Path) -> Result<Self, String> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: {e}"))?;
        let doc: Value = serde_json::from_str(&text).map_err(|e| format!("{file}: {e}"))?;
        Self::from_value(&doc, urdf_dir).map_err(|e| format!("{file}: {e}"))
    }

    /// Builds from a parsed document.
    pub fn from_value(doc: &Value, urdf_dir: &Path) -> Result<Self, String> {
        if doc["format"] != "rgf-fabrics-golden/1" {
            return Err("format: expected \"rgf-fabrics-golden/1\"".into());
        }
        let cfg = doc["config"]
            .as_object()
            .ok_or_else(|| err("config: expected an object"))?;
        for key in cfg.keys() {
            if !KNOWN_KEYS.contains(&key.as_str()) {
                return Err(format!("config.{key}: unknown configuration key"));
            }
        }
        let c = &doc["config"];
        let pp = c["planner_parameters"]
            .as_object()
            .ok_or_else(|| err("config.planner_parameters: expected an object"))?;
        for (key, val) in pp {
            let expect = REFERENCE_EXPRESSIONS
                .iter()
                .find(|(k, _)| k == key)
                .ok_or_else(|| format!("config.planner_parameters.{key}: unknown parameter"))?
                .1;
            let got = str_of(val, &format!("config.planner_parameters.{key}"))?;
            let squash = |s: &str| s.split_whitespace().collect::<String>();
            if squash(got) != squash(expect) {
                return Err(format!(
                    "config.planner_parameters.{key}: expression {got:?} is not the reference default this check implements"
                ));
            }
        }
        if c["concretize_mode"] != "acc" {
            return Err("config.concretize_mode: only \"acc\" is supported".into());
        }
        let mut params = FabricParams::reference();
        if let Some(e) = c.get("eps") {
            params.eps = f64_of(e, "config.eps")?;
        }

        // URDF, checked by hash.
        let urdf_name = str_of(&c["urdf_file"], "config.urdf_file")?;
        let urdf_path = urdf_dir.join(urdf_name);
        let urdf =
            std::fs::read(&urdf_path).map_err(|e| format!("{}: {e}", urdf_path.display()))?;
        let sha = Sha256::digest(&urdf);
        let sha_hex: String = sha.iter().map(|b| format!("{b:02x}")).collect();
        let want = str_of(&c["urdf_sha256"], "config.urdf_sha256")?;
        if sha_hex != want {
            return Err(format!(
                "config.urdf_sha256: {} has sha256 {sha_hex}, the file was made with {want}",
                urdf_path.display()
            ));
        }
        let urdf = String::from_utf8(urdf).map_err(|_| "URDF is not UTF-8".to_string())?;

        // Robot config with spheres at link origins.
        let joints: Vec<String> = c["joint_order"]
            .as_array()
            .ok_or_else(|| err("config.joint_order: expected an array"))?
            .iter()
            .map(|j| str_of(j, "config.joint_order[]").map(str::to_owned))
            .collect::<Result<_, _>>()?;
        let radii = c["collision_radii"]
            .as_object()
            .ok_or_else(|| err("config.collision_radii: expected an object"))?;
        let mut spheres = Vec::new();
        for (i, l) in c["collision_links"]
            .as_array()
            .ok_or_else(|| err("config.collision_links: expected an array"))?
            .iter()
            .enumerate()
        {
            let link = str_of(l, &format!("config.collision_links[{i}]"))?;
            let r = radii
                .get(link)
                .ok_or_else(|| format!("config.collision_radii: no radius for {link}"))?;
            spheres.push(SphereConfig {
                link: link.into(),
                center: [0.0; 3],
                radius: f64_of(r, &format!("config.collision_radii.{link}"))?,
            });
        }
        let mut pairs = Vec::new();
        if let Some(scp) = c["self_collision_pairs"].as_object() {
            for (key, links) in scp {
                for l in links.as_array().ok_or_else(|| {
                    format!("config.self_collision_pairs.{key}: expected an array")
                })? {
                    let l = str_of(l, &format!("config.self_collision_pairs.{key}[]"))?;
                    if !radii.contains_key(key) || !radii.contains_key(l) {
                        return Err(format!(
                            "config.self_collision_pairs.{key}: both links need a collision radius"
                        ));
                    }
                    pairs.push([l.to_owned(), key.clone()]);
                }
            }
        }
        let robot = RobotConfig {
            model: ModelSection {
                urdf: urdf_name.into(),
                root: str_of(&c["fk"]["root_link"], "config.fk.root_link")?.into(),
                end_effector: str_of(&c["end_effector_frame"], "config.end_effector_frame")?.into(),
                joints,
                extra_frames: Vec::new(),
            },
            // Not used by the fabric step; the reference has no acceleration limits.
            limits: LimitsSection {
                acceleration: vec![1.0; 9],
            },
            spheres,
            self_collision: SelfCollisionSection { pairs },
        };
        let model = Model::<9>::from_urdf_str(&urdf, urdf_name, &robot, "golden config")
            .map_err(|e| e.to_string())?;
        // The limits the reference used must be the URDF's.
        let lims = c["joint_limits"]
            .as_array()
            .ok_or_else(|| err("config.joint_limits: expected an array"))?;
        for (i, l) in lims.iter().enumerate() {
            let l = vec_of(l, &format!("config.joint_limits[{i}]"))?;
            if l.len() != 2
                || (l[0] - model.lower()[i]).abs() > 1e-12
                || (l[1] - model.upper()[i]).abs() > 1e-12
            {
                return Err(format!("config.joint_limits[{i}]: differs from the URDF"));
            }
        }

        // Goal composition: subgoal0 primary, then the others in key order.
        let comp = c["goal_composition"]
            .as_object()
            .ok_or_else(|| err("config.goal_composition: expected an object"))?;
        let runtime = &c["goal_runtime"];
        let mut goal = Goal::none();
        let mut keys: Vec<&String> = comp.keys().collect();
        keys.sort_by_key(|k| {
            k.trim_start_matches("subgoal")
                .parse::<usize>()
                .unwrap_or(usize::MAX)
        });
        for (j, key) in keys.into_iter().enumerate() {
            let sg = &comp[key];
            let what = format!("config.goal_composition.{key}");
            let idx = vec_of(&sg["indices"], &format!("{what}.indices"))?;
            if idx != [0.0, 1.0, 2.0] {
                return Err(format!("{what}.indices: only [0, 1, 2] is supported"));
            }
            if sg["type"] != "staticSubGoal" {
                return Err(format!("{what}.type: only staticSubGoal is supported"));
            }
            if (j == 0) != (sg["is_primary_goal"] == true) {
                return Err(format!(
                    "{what}.is_primary_goal: subgoal0 must be the primary goal"
                ));
            }
            let frame = |name: &str| {
                model
                    .frame_index(name)
                    .ok_or_else(|| format!("{what}: unknown link {name}"))
            };
            let child = frame(str_of(&sg["child_link"], &format!("{what}.child_link"))?)?;
            let parent_name = str_of(&sg["parent_link"], &format!("{what}.parent_link"))?;
            let map = if parent_name == robot.model.root {
                TaskMap::Point {
                    frame: child,
                    offset: Vector3::zeros(),
                }
            } else {
                TaskMap::Relative {
                    child,
                    parent: frame(parent_name)?,
                }
            };
            let weight = match &runtime[format!("weight_goal_{j}")] {
                Value::Null => f64_of(&sg["weight"], &format!("{what}.weight"))?,
                w => f64_of(w, &format!("config.goal_runtime.weight_goal_{j}"))?,
            };
            let target = match &runtime[format!("x_goal_{j}")] {
                Value::Array(_) => v3_of(&runtime[format!("x_goal_{j}")], "x_goal")?,
                // Per-sample goal (the primary); filled in per sample.
                _ => Vector3::zeros(),
            };
            goal.tasks
                .push(AttractorTask {
                    map,
                    target,
                    velocity: Vector3::zeros(),
                    acceleration: Vector3::zeros(),
                    weight,
                })
                .map_err(|_| format!("{what}: too many sub-goals"))?;
        }

        let samples = doc["samples"]
            .as_array()
            .ok_or_else(|| err("samples: expected an array"))?
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let w = |k: &str| format!("samples[{i}].{k}");
                Ok(Sample {
                    q: v9_of(&s["q"], &w("q"))?,
                    qd: v9_of(&s["qdot"], &w("qdot"))?,
                    goal: v3_of(&s["goal"], &w("goal"))?,
                    obstacles: obstacles_of(&s["obstacles"], &w("obstacles"))?,
                    qdd: v9_of(&s["qddot"], &w("qddot"))?,
                    qdd_lu: v9_of(&s["qddot_lu"], &w("qddot_lu"))?,
                    cutoff: !s["cutoff"].is_null(),
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        if samples.is_empty() {
            return Err(
                "samples: empty (a golden file with nothing to compare proves nothing)".into(),
            );
        }
        let rollouts = doc["rollouts"]
            .as_array()
            .map(|a| a.as_slice())
            .unwrap_or(&[])
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let w = |k: &str| format!("rollouts[{i}].{k}");
                let steps_f = f64_of(&r["steps"], &w("steps"))?;
                if !((1.0..=1e6).contains(&steps_f) && steps_f.fract() == 0.0) {
                    return Err(format!(
                        "{}: {steps_f} must be a whole number in 1..=1e6",
                        w("steps")
                    ));
                }
                let steps = steps_f as usize;
                let dt = f64_of(&r["dt"], &w("dt"))?;
                if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
                    return Err(format!("{}: {dt} must be in (0, 1] s", w("dt")));
                }
                let until = [
                    &r["first_step_negative_leaf_x"],
                    &r["first_step_action_zeroed"],
                ]
                .iter()
                .filter_map(|v| v.as_u64())
                .map(|v| v as usize)
                .min();
                let compare_until = if r["kind"] == "stress" {
                    until.unwrap_or(steps)
                } else {
                    steps
                };
                let records = r["records"]
                    .as_array()
                    .ok_or_else(|| w("records: expected an array"))?
                    .iter()
                    .map(|rec| {
                        Ok((
                            f64_of(&rec["k"], &w("records[].k"))? as usize,
                            v9_of(&rec["q"], &w("records[].q"))?,
                            v9_of(&rec["qdot"], &w("records[].qdot"))?,
                        ))
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                Ok(Rollout {
                    id: r["id"].as_u64().unwrap_or(i as u64),
                    kind: str_of(&r["kind"], &w("kind"))?.into(),
                    q0: v9_of(&r["q0"], &w("q0"))?,
                    qd0: v9_of(&r["qdot0"], &w("qdot0"))?,
                    goal: v3_of(&r["goal"], &w("goal"))?,
                    obstacles: obstacles_of(&r["obstacles"], &w("obstacles"))?,
                    dt,
                    steps,
                    compare_until,
                    records,
                })
            })
            .collect::<Result<Vec<_>, String>>()?;

        Ok(Self {
            name: str_of(&c["name"], "config.name").unwrap_or("").to_owned(),
            model,
            fabric: Fabric::new(params)?,
            goal,
            samples,
            rollouts,
        })
    }

    fn goal_for(&self, primary: &Vector3<f64>) -> Goal {
        let mut g = self.goal.clone();
        if let Some(t) = g.tasks.first_mut() {
            t.target = *primary;
        }
        g
    }

    /// Our q̈ at one sample.
    pub fn qdd(&self, data: &mut FabricData<9>, s: &Sample) -> Result<V9, String> {
        let goal = self.goal_for(&s.goal);
        let state = State { q: s.q, qd: s.qd };
        self.fabric
            .step(&self.model, data, &state, &goal, &s.obstacles, 0.0)
            .map(|c| c.qdd)
            .map_err(|e| e.to_string())
    }

    /// Runs a rollout with the reference's integrator; returns (step, q, q̇) at every step
    /// 0..=steps.
    pub fn rollout(&self, data: &mut FabricData<9>, r: &Rollout) -> Result<Vec<(V9, V9)>, String> {
        let goal = self.goal_for(&r.goal);
        let (mut q, mut qd) = (r.q0, r.qd0);
        let mut out = Vec::with_capacity(r.steps + 1);
        out.push((q, qd));
        for k in 0..r.steps {
            let c = match self.fabric.step(
                &self.model,
                data,
                &State { q, qd },
                &goal,
                &r.obstacles,
                r.dt,
            ) {
                Ok(c) => c,
                // Past the compared part the reference itself is off the rails (a leaf
                // with x < 0 makes its metric indefinite): stop there.
                Err(_) if k >= r.compare_until => break,
                Err(e) => return Err(format!("rollout {} step {k}: {e}", r.id)),
            };
            q += qd * r.dt;
            qd += c.qdd * r.dt;
            out.push((q, qd));
        }
        Ok(out)
    }

    /// Compares every sample and rollout.
    pub fn check(&self) -> Result<Report, String> {
        let mut data = FabricData::new(&self.model);
        let mut rep = Report::default();
        for s in &self.samples {
            let ours = self.qdd(&mut data, s)?;
            let scale = s.qdd.amax().max(1.0);
            let abs = (ours - s.qdd).amax();
            let rel = abs / scale;
            let raw = data.root.qdd_raw;
            let rel_lu = if s.cutoff {
                0.0
            } else {
                (raw - s.qdd_lu).amax() / s.qdd_lu.amax().max(1.0)
            };
            rep.samples += 1;
            rep.max_abs_err = rep.max_abs_err.max(abs);
            rep.max_rel_err = rep.max_rel_err.max(rel);
            rep.max_rel_err_vs_lu = rep.max_rel_err_vs_lu.max(rel_lu);
            rep.reference_cutoffs += s.cutoff as usize;
            if rel.is_nan() || rel > SAMPLE_TOL {
                rep.failures += 1;
            }
        }
        for r in &self.rollouts {
            let traj = self.rollout(&mut data, r)?;
            let mut worst: f64 = 0.0;
            for (k, q, _) in &r.records {
                if *k > r.compare_until || *k >= traj.len() {
                    continue;
                }
                worst = worst.max((traj[*k].0 - q).amax());
            }
            rep.rollouts += 1;
            rep.rollout_max_q_err = rep.rollout_max_q_err.max(worst);
            rep.rollouts_tracking += (worst <= ROLLOUT_TOL) as usize;
        }
        Ok(rep)
    }
}
