//! Scenario files (TOML, `deny_unknown_fields`): robots, tables, objects with their grasp
//! candidates, people walking waypoint paths, static spheres, duration, success tolerances
//! and the per-seed randomization ranges of a batch. [`Scenario::load`] parses and checks
//! every value (errors name the file and the field); [`Scenario::instantiate`] draws one
//! seeded variation as a concrete [`Scene`].
//!
//! Why over 600 lines: the scenario format is one schema — its types, every field's check and the
//! seeded instantiation (about 820 lines of code with the `[family]` checks, the rest unit
//! tests; the family draw itself is in `family.rs`).

use super::family::FamilySpec;
pub use super::person::ScenePerson;
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rgf_controller::config::{parse_toml_all, read_text, ConfigErrors, FileErrors};
use serde::Deserialize;
use std::path::Path;

fn d_duration() -> f64 {
    30.0
}
fn d_pos_tol() -> f64 {
    0.02
}
fn d_ang_tol() -> f64 {
    0.1
}
fn d_hold() -> f64 {
    0.2
}
fn d_stall() -> f64 {
    5.0
}
fn d_stall_speed() -> f64 {
    0.01
}
fn d_angle() -> [f64; 2] {
    [0.0, 0.0]
}
fn d_height() -> f64 {
    1.75
}
fn d_person_radius() -> f64 {
    0.25
}
fn d_one() -> f64 {
    1.0
}
fn d_true() -> bool {
    true
}

/// A scenario file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name (default: the file stem).
    #[serde(default)]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Simulated duration (s).
    #[serde(default = "d_duration")]
    pub duration_s: f64,
    /// Success tolerances.
    #[serde(default)]
    pub success: Success,
    /// Per-seed randomization ranges.
    #[serde(default)]
    pub randomize: Randomize,
    /// A family of layouts, one drawn per seed ([`super::family`]); a family file has no
    /// robots, tables, objects, people or spheres of its own.
    #[serde(default)]
    pub family: Option<FamilySpec>,
    /// Robots (at least one, unless the file is a family).
    #[serde(default, rename = "robot")]
    pub robots: Vec<RobotSpec>,
    /// Tables (boxes standing on the floor).
    #[serde(default, rename = "table")]
    pub tables: Vec<TableSpec>,
    /// Objects with their grasp candidates.
    #[serde(default, rename = "object")]
    pub objects: Vec<ObjectSpec>,
    /// People walking waypoint paths.
    #[serde(default, rename = "person")]
    pub people: Vec<PersonSpec>,
    /// Static spheres.
    #[serde(default, rename = "sphere")]
    pub spheres: Vec<SphereSpec>,
}

/// `[success]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Success {
    /// Tool-frame distance to the grasp point (m).
    #[serde(default = "d_pos_tol")]
    pub position_tolerance_m: f64,
    /// Orientation tolerance: free-axis misalignment and approach angle outside the
    /// object's interval (rad).
    #[serde(default = "d_ang_tol")]
    pub angle_tolerance_rad: f64,
    /// The grasp pose must be held this long (s).
    #[serde(default = "d_hold")]
    pub hold_s: f64,
    /// End the run early (remaining robots: deadlock) when no robot that has not grasped
    /// moved faster than `stall_speed_mps` for this long and every person has stopped (s).
    #[serde(default = "d_stall")]
    pub stall_s: f64,
    /// Speed below which a robot counts as stalled (tool and base, m/s).
    #[serde(default = "d_stall_speed")]
    pub stall_speed_mps: f64,
}

impl Default for Success {
    fn default() -> Self {
        Self {
            position_tolerance_m: d_pos_tol(),
            angle_tolerance_rad: d_ang_tol(),
            hold_s: d_hold(),
            stall_s: d_stall(),
            stall_speed_mps: d_stall_speed(),
        }
    }
}

/// `[randomize]`: every value is a half-width of a uniform perturbation drawn per seed.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Randomize {
    /// Robot start x and y (m).
    #[serde(default)]
    pub robot_xy_m: f64,
    /// Robot start yaw (rad).
    #[serde(default)]
    pub robot_yaw_rad: f64,
    /// Object x and y (m), the grasp candidate moves with it.
    #[serde(default)]
    pub object_xy_m: f64,
    /// Rotation of each grasp candidate about the world vertical (rad).
    #[serde(default)]
    pub object_yaw_rad: f64,
    /// Relative change of each person's speed (fraction, e.g. 0.2 = ±20 %).
    #[serde(default)]
    pub person_speed_frac: f64,
    /// Person start delay added, uniform in [0, this] (s).
    #[serde(default)]
    pub person_delay_s: f64,
}

/// `[[robot]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// ROS 2 namespace (unique), e.g. "robot1".
    pub namespace: String,
    /// Start pose of the base [x, y, yaw] (m, m, rad), world frame.
    pub start: [f64; 3],
    /// Arm joints at start (rad); default: the mock HAL's `initial_positions`.
    #[serde(default)]
    pub arm: Option<[f64; 6]>,
    /// Name of the object this robot grasps (its first, with a place: it moves it).
    pub object: String,
    /// Pick and place: the objects it moves after `object`, in order (each with a place).
    #[serde(default)]
    pub then: Vec<String>,
}

/// `[[table]]`: a box standing on the floor.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Centre of the footprint [x, y] (m).
    pub center: [f64; 2],
    /// Footprint [length along the table's x, width] (m).
    pub size: [f64; 2],
    /// Height of the top (m).
    pub height: f64,
    /// Height of the underside (m): 0, standing on the floor; above it, a board held up by
    /// something not modelled (a shelf's: boxes stacked at heights make a shelf).
    #[serde(default)]
    pub bottom: f64,
    /// Rotation about the vertical (rad).
    #[serde(default)]
    pub yaw: f64,
}

/// `[[object]]`: a grasp point with its candidate frame.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Name (unique), referenced by robots.
    pub name: String,
    /// Grasp point (world, m).
    pub position: [f64; 3],
    /// The candidate's approach axis (its z, the direction the gripper moves into the
    /// object), world frame; normalized.
    pub approach: [f64; 3],
    /// The candidate's free axis (its x): the gripper's x stays aligned with it and the
    /// approach may rotate about it; must be perpendicular to `approach`; normalized.
    pub free_axis: [f64; 3],
    /// Approach-angle interval [min, max] (rad) about the free axis, 0 = the candidate.
    #[serde(default = "d_angle")]
    pub angle: [f64; 2],
    /// Pick and place: where its grasp point goes (world, m; jittered by
    /// `randomize.object_xy_m` like the object). The place is a grasp of the spot: the
    /// same frame, free axis and interval. Absent: grasp only.
    #[serde(default)]
    pub place: Option<[f64; 3]>,
    /// Width between the fingers when held (m), (0, 0.085] (the mock's open gap).
    #[serde(default = "d_width")]
    pub width_m: f64,
}

fn d_width() -> f64 {
    0.04
}

/// `[[person]]`: a person walking a polyline at constant speed, then standing still.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonSpec {
    /// Waypoints [x, y] (m); at least two.
    pub path: Vec<[f64; 2]>,
    /// Walking speed (m/s).
    pub speed_mps: f64,
    /// Whether the path closes (last waypoint back to the first).
    #[serde(default = "d_true")]
    pub closed: bool,
    /// How many times the path is walked before stopping (fractional allowed).
    #[serde(default = "d_one")]
    pub laps: f64,
    /// Standing still before walking (s).
    #[serde(default)]
    pub start_delay_s: f64,
    /// Body radius (m).
    #[serde(default = "d_person_radius")]
    pub radius: f64,
    /// Height (m).
    #[serde(default = "d_height")]
    pub height: f64,
    /// "capsule" (one capsule) or "spheres" (a stack of spheres).
    #[serde(default)]
    pub shape: PersonShape,
}

/// How a person is modelled.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PersonShape {
    /// One vertical capsule.
    #[default]
    Capsule,
    /// Stacked spheres of the person's radius.
    Spheres,
}

/// `[[sphere]]`: a static sphere.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Centre (m).
    pub center: [f64; 3],
    /// Radius (m).
    pub radius: f64,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Scenario {
    /// Reads, parses and checks a file: every error, each naming the file and the field
    /// (a file that does not parse gives its one parse error).
    pub fn load(path: &Path) -> Result<Self, ConfigErrors> {
        let text = read_text(path)?;
        let mut s = Self::from_toml_str(&text, &path.display().to_string())?;
        if s.name.is_empty() {
            s.name = path
                .file_stem()
                .map(|x| x.to_string_lossy().into_owned())
                .unwrap_or_default();
        }
        Ok(s)
    }

    /// Parses and checks TOML text; `file` names it in errors (see [`Scenario::load`]).
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ConfigErrors> {
        let mut all = ConfigErrors::new();
        let Some(s) = parse_toml_all::<Self>(text, file, &mut all) else {
            return Err(all);
        };
        s.check(&mut all.file(file));
        all.into_result(s)
    }

    /// Every problem, each naming `file` and its field.
    pub fn validate(&self, file: &str) -> Result<(), ConfigErrors> {
        rgf_hal::config::validated(file, |e| self.check(e))
    }

    /// Every problem, added to `e`, each naming its field (one message per item: an item's
    /// later checks are skipped once one failed).
    pub fn check(&self, e: &mut FileErrors<'_>) {
        e.check(
            self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0,
            "duration_s",
            format!("{} must be in (0, 3600]", self.duration_s),
        );
        let su = &self.success;
        for (v, n) in [
            (su.position_tolerance_m, "success.position_tolerance_m"),
            (su.angle_tolerance_rad, "success.angle_tolerance_rad"),
            (su.stall_s, "success.stall_s"),
            (su.stall_speed_mps, "success.stall_speed_mps"),
        ] {
            e.check(
                v.is_finite() && v > 0.0,
                n,
                format!("{v} must be finite and > 0"),
            );
        }
        e.check(
            su.hold_s.is_finite() && su.hold_s >= 0.0,
            "success.hold_s",
            format!("{} must be >= 0", su.hold_s),
        );
        let r = &self.randomize;
        for (v, n) in [
            (r.robot_xy_m, "randomize.robot_xy_m"),
            (r.robot_yaw_rad, "randomize.robot_yaw_rad"),
            (r.object_xy_m, "randomize.object_xy_m"),
            (r.object_yaw_rad, "randomize.object_yaw_rad"),
            (r.person_speed_frac, "randomize.person_speed_frac"),
            (r.person_delay_s, "randomize.person_delay_s"),
        ] {
            e.check(
                v.is_finite() && v >= 0.0,
                n,
                format!("{v} must be finite and >= 0"),
            );
        }
        e.check(
            r.person_speed_frac.is_nan() || r.person_speed_frac < 1.0,
            "randomize.person_speed_frac",
            "must be < 1",
        );
        match &self.family {
            Some(f) => {
                f.check(e);
                let r = &self.randomize;
                let jitter = [
                    r.robot_xy_m,
                    r.robot_yaw_rad,
                    r.object_xy_m,
                    r.object_yaw_rad,
                    r.person_speed_frac,
                    r.person_delay_s,
                ];
                e.check(
                    jitter.iter().all(|v| *v == 0.0),
                    "randomize",
                    "a [family] file draws its whole layout per seed; [randomize] does not apply",
                );
                let own = [
                    ("robot", self.robots.len()),
                    ("table", self.tables.len()),
                    ("object", self.objects.len()),
                    ("person", self.people.len()),
                    ("sphere", self.spheres.len()),
                ];
                for (what, n) in own {
                    e.check(
                        n == 0,
                        what,
                        format!("a [family] file draws its layout; found {n} [[{what}]]"),
                    );
                }
            }
            None => e.check(
                !self.robots.is_empty(),
                "robot",
                "at least one [[robot]] is required (or a [family])",
            ),
        }
        e.check(
            self.robots.len() <= 8,
            "robot",
            format!(
                "at most 8 robots are supported, found {}",
                self.robots.len()
            ),
        );
        for (i, o) in self.objects.iter().enumerate() {
            let at = |k: &str| format!("object[{i}].{k}");
            let named = |m: &str| format!("{m} (object {:?})", o.name);
            let [a0, a1] = o.angle;
            let (a, x) = (Vector3::from(o.approach), Vector3::from(o.free_axis));
            let failed = if o.name.is_empty() {
                Some((at("name"), "must not be empty".to_owned()))
            } else if self.objects[..i].iter().any(|p| p.name == o.name) {
                Some((at("name"), named("duplicate name")))
            } else if !finite(&o.position) || !finite(&o.approach) || !finite(&o.free_axis) {
                Some((format!("object[{i}]"), named("non-finite number")))
            } else if a.norm() < 1e-9 || x.norm() < 1e-9 {
                Some((
                    at("approach/free_axis"),
                    named("`approach` and `free_axis` must be non-zero"),
                ))
            } else if (a.normalize().dot(&x.normalize())).abs() > 1e-3 {
                Some((
                    at("approach/free_axis"),
                    named("`approach` and `free_axis` must be perpendicular"),
                ))
            } else if !(finite(&o.angle) && 0.0 <= a0 && a0 <= a1 && a1 <= std::f64::consts::PI) {
                Some((
                    at("angle"),
                    named(&format!("[{a0}, {a1}]: need 0 <= min <= max <= pi")),
                ))
            } else if o
                .place
                .is_some_and(|p| !finite(&p) || p[0].abs() > 9.0 || p[1].abs() > 9.0)
            {
                Some((at("place"), named("must be finite and within ±9 m")))
            } else if !(o.width_m > 0.0 && o.width_m <= 0.085) {
                Some((
                    at("width_m"),
                    named(&format!("{} must be in (0, 0.085] m", o.width_m)),
                ))
            } else {
                None
            };
            if let Some((field, reason)) = failed {
                e.invalid(field, reason);
            }
        }
        for (i, rb) in self.robots.iter().enumerate() {
            let at = |k: &str| format!("robot[{i}].{k}");
            let named = |m: &str| format!("{m} (robot {})", rb.namespace);
            let failed = if rb.namespace.is_empty()
                || !rb
                    .namespace
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_')
            {
                Some((
                    at("namespace"),
                    format!(
                        "{:?} must be a non-empty ROS name ([A-Za-z0-9_])",
                        rb.namespace
                    ),
                ))
            } else if self.robots[..i].iter().any(|p| p.namespace == rb.namespace) {
                Some((at("namespace"), named("duplicate namespace")))
            } else if !finite(&rb.start) || rb.arm.is_some_and(|a| !finite(&a)) {
                Some((format!("robot[{i}]"), named("non-finite number")))
            } else if rb.start[0].abs() > 9.0 || rb.start[1].abs() > 9.0 {
                Some((
                    at("start"),
                    named("must be within ±9 m (the base joints' range)"),
                ))
            } else if !self.objects.iter().any(|o| o.name == rb.object) {
                Some((
                    at("object"),
                    named(&format!("{:?} names no [[object]]", rb.object)),
                ))
            } else if let Some((k, n)) = rb.then.iter().enumerate().find(|(_, n)| {
                !self
                    .objects
                    .iter()
                    .any(|o| &o.name == *n && o.place.is_some())
            }) {
                Some((
                    format!("robot[{i}].then[{k}]"),
                    named(&format!("{n:?} names no [[object]] with a place")),
                ))
            } else if !rb.then.is_empty()
                && !self
                    .objects
                    .iter()
                    .any(|o| o.name == rb.object && o.place.is_some())
            {
                Some((
                    at("then"),
                    named("needs `object` to have a place too (it is the first job)"),
                ))
            } else {
                None
            };
            if let Some((field, reason)) = failed {
                e.invalid(field, reason);
            }
        }
        for (i, t) in self.tables.iter().enumerate() {
            let numbers = [t.height, t.bottom, t.yaw];
            if !(finite(&t.center) && finite(&t.size) && numbers.iter().all(|v| v.is_finite())) {
                e.invalid(format!("table[{i}]"), "non-finite number");
            } else if !(t.size[0] > 0.0 && t.size[1] > 0.0 && t.height > 0.0) {
                e.invalid(
                    format!("table[{i}].size/height"),
                    "`size` and `height` must be > 0",
                );
            } else if !(0.0..t.height).contains(&t.bottom) {
                e.invalid(
                    format!("table[{i}].bottom"),
                    format!("{} must be in [0, height = {})", t.bottom, t.height),
                );
            }
        }
        for (i, p) in self.people.iter().enumerate() {
            if p.path.len() < 2 {
                e.invalid(format!("person[{i}].path"), "at least two waypoints");
                continue;
            }
            if p.path.iter().any(|w| !finite(w)) {
                e.invalid(format!("person[{i}].path"), "non-finite number");
                continue;
            }
            let before = e.count();
            for (v, n) in [
                (p.speed_mps, "speed_mps"),
                (p.radius, "radius"),
                (p.height, "height"),
            ] {
                e.check(
                    v.is_finite() && v > 0.0,
                    format!("person[{i}].{n}"),
                    format!("{v} must be finite and > 0"),
                );
            }
            if e.count() > before {
                continue;
            }
            if p.height < 2.0 * p.radius {
                e.invalid(format!("person[{i}].height"), "must be >= 2 radius");
                continue;
            }
            for (v, n) in [(p.laps, "laps"), (p.start_delay_s, "start_delay_s")] {
                e.check(
                    v.is_finite() && v >= 0.0,
                    format!("person[{i}].{n}"),
                    format!("{v} must be finite and >= 0"),
                );
            }
        }
        for (i, s) in self.spheres.iter().enumerate() {
            e.check(
                finite(&s.center) && s.radius.is_finite() && s.radius > 0.0,
                format!("sphere[{i}]"),
                "centre must be finite and radius > 0",
            );
        }
    }

    /// What the robot model says about this scenario, added to `e`: every robot's `arm`
    /// inside the arm joints' limits, and every start (with `[randomize] robot_xy_m`) inside
    /// the base joints' limits. Field names as in the scenario file.
    pub fn check_model(&self, model: &rgf_controller::model::Model<9>, e: &mut FileErrors<'_>) {
        let (lo, hi) = (model.lower(), model.upper());
        let r = self.randomize.robot_xy_m;
        for (i, rb) in self.robots.iter().enumerate() {
            for k in 0..2 {
                let x = rb.start[k];
                e.check(
                    !(x.is_finite() && (x - r < lo[k] || x + r > hi[k])),
                    format!("robot[{i}].start[{k}]"),
                    format!(
                        "{x} ± randomize.robot_xy_m {r} leaves the base joint {}'s range [{}, {}] m (robot {})",
                        model.joint_names()[k],
                        lo[k],
                        hi[k],
                        rb.namespace,
                    ),
                );
            }
            if let Some(arm) = rb.arm {
                for (j, q) in arm.iter().enumerate() {
                    let d = 3 + j;
                    e.check(
                        !(q.is_finite() && (*q < lo[d] || *q > hi[d])),
                        format!("robot[{i}].arm[{j}]"),
                        format!(
                            "{q} is outside {}'s limits [{}, {}] rad (robot {})",
                            model.joint_names()[d],
                            lo[d],
                            hi[d],
                            rb.namespace,
                        ),
                    );
                }
            }
        }
    }

    /// The scene of `seed`: a family's drawn layout (with a witness grasp per robot,
    /// checked on `model`, the robots' arms starting at `arm0`), or this file's layout with
    /// its `[randomize]` jitter. An error names the family and seed that gave no layout.
    pub fn scene(
        &self,
        model: &rgf_controller::model::Model<9>,
        arm0: [f64; 6],
        seed: u64,
    ) -> Result<Scene, String> {
        match &self.family {
            Some(f) => f.draw(self, model, arm0, seed),
            None => Ok(self.instantiate(seed)),
        }
    }

    /// One seeded variation of this file's own layout (every `[randomize]` range drawn from
    /// `seed`); for a family file use [`Self::scene`].
    pub fn instantiate(&self, seed: u64) -> Scene {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x05EE_D0F5_CE4E);
        let r = &self.randomize;
        let mut u = |h: f64| {
            if h > 0.0 {
                rng.random_range(-h..h)
            } else {
                0.0
            }
        };
        let robots_xy: Vec<[f64; 3]> = self
            .robots
            .iter()
            .map(|_| [u(r.robot_xy_m), u(r.robot_xy_m), u(r.robot_yaw_rad)])
            .collect();
        let objects_d: Vec<[f64; 3]> = self
            .objects
            .iter()
            .map(|_| [u(r.object_xy_m), u(r.object_xy_m), u(r.object_yaw_rad)])
            .collect();
        let people_d: Vec<[f64; 2]> = self
            .people
            .iter()
            .map(|_| {
                [
                    u(r.person_speed_frac),
                    0.5 * r.person_delay_s + u(0.5 * r.person_delay_s),
                ]
            })
            .collect();
        // Drawn after everything else, so scenes without places draw what they always did.
        let places_d: Vec<[f64; 2]> = self
            .objects
            .iter()
            .map(|o| match o.place {
                Some(_) => [u(r.object_xy_m), u(r.object_xy_m)],
                None => [0.0; 2],
            })
            .collect();
        let objects: Vec<SceneObject> = self
            .objects
            .iter()
            .zip(&objects_d)
            .zip(&places_d)
            .map(|((o, d), pd)| {
                let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), d[2]);
                let z = yaw * Vector3::from(o.approach).normalize();
                let x = yaw * Vector3::from(o.free_axis).normalize();
                let x = (x - z * x.dot(&z)).normalize();
                let rot = Matrix3::from_columns(&[x, z.cross(&x), z]);
                SceneObject {
                    name: o.name.clone(),
                    position: Vector3::new(
                        o.position[0] + d[0],
                        o.position[1] + d[1],
                        o.position[2],
                    ),
                    rotation: rot,
                    angle: o.angle,
                    place: o
                        .place
                        .map(|p| Vector3::new(p[0] + pd[0], p[1] + pd[1], p[2])),
                    width_m: o.width_m,
                }
            })
            .collect();
        Scene {
            name: self.name.clone(),
            seed,
            duration_s: self.duration_s,
            success: self.success.clone(),
            robots: self
                .robots
                .iter()
                .zip(&robots_xy)
                .map(|(rb, d)| SceneRobot {
                    namespace: rb.namespace.clone(),
                    start: [rb.start[0] + d[0], rb.start[1] + d[1], rb.start[2] + d[2]],
                    arm: rb.arm,
                    object: self
                        .objects
                        .iter()
                        .position(|o| o.name == rb.object)
                        .expect("validated"),
                    then: rb
                        .then
                        .iter()
                        .map(|n| {
                            self.objects
                                .iter()
                                .position(|o| &o.name == n)
                                .expect("validated")
                        })
                        .collect(),
                })
                .collect(),
            tables: self
                .tables
                .iter()
                .map(|t| SceneTable {
                    center: Vector3::new(t.center[0], t.center[1], 0.5 * (t.height + t.bottom)),
                    half_extents: Vector3::new(
                        0.5 * t.size[0],
                        0.5 * t.size[1],
                        0.5 * (t.height - t.bottom),
                    ),
                    yaw: t.yaw,
                })
                .collect(),
            objects,
            people: self
                .people
                .iter()
                .zip(&people_d)
                .map(|(p, d)| ScenePerson {
                    path: p.path.clone(),
                    closed: p.closed,
                    laps: p.laps,
                    speed: p.speed_mps * (1.0 + d[0]),
                    start_delay_s: p.start_delay_s + d[1],
                    radius: p.radius,
                    height: p.height,
                    shape: p.shape,
                })
                .collect(),
            spheres: self
                .spheres
                .iter()
                .map(|s| (Vector3::from(s.center), s.radius))
                .collect(),
            witnesses: Vec::new(),
        }
    }
}

/// One concrete variation of a scenario.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Scenario name.
    pub name: String,
    /// The seed it was drawn with.
    pub seed: u64,
    /// Duration (s).
    pub duration_s: f64,
    /// Success tolerances.
    pub success: Success,
    /// Robots.
    pub robots: Vec<SceneRobot>,
    /// Tables.
    pub tables: Vec<SceneTable>,
    /// Objects.
    pub objects: Vec<SceneObject>,
    /// People.
    pub people: Vec<ScenePerson>,
    /// Static spheres (centre, radius).
    pub spheres: Vec<(Vector3<f64>, f64)>,
    /// A family scene's witness grasp per robot (robot order; [`super::witness`]); empty
    /// for a fixed scenario.
    pub witnesses: Vec<[f64; 9]>,
}

/// A robot of a scene.
#[derive(Debug, Clone)]
pub struct SceneRobot {
    /// Namespace.
    pub namespace: String,
    /// Start [x, y, yaw].
    pub start: [f64; 3],
    /// Arm start, if not the mock's default.
    pub arm: Option<[f64; 6]>,
    /// Index of its object.
    pub object: usize,
    /// Pick and place: the objects it moves after `object`.
    pub then: Vec<usize>,
}

/// A table of a scene (a box on the floor).
#[derive(Debug, Clone, Copy)]
pub struct SceneTable {
    /// Box centre.
    pub center: Vector3<f64>,
    /// Half extents.
    pub half_extents: Vector3<f64>,
    /// Yaw.
    pub yaw: f64,
}

impl SceneTable {
    /// Box-to-world rotation.
    pub fn rotation(&self) -> Matrix3<f64> {
        *Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw).matrix()
    }
    /// Footprint corners (x, y), counter-clockwise.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let r = self.rotation();
        let h = self.half_extents;
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(a, b)| {
            let p = self.center + r * Vector3::new(a * h.x, b * h.y, 0.0);
            [p.x, p.y]
        })
    }
}

/// An object of a scene.
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// Name.
    pub name: String,
    /// Grasp point.
    pub position: Vector3<f64>,
    /// Candidate frame (columns: free axis x, y, approach z).
    pub rotation: Matrix3<f64>,
    /// Approach-angle interval (rad).
    pub angle: [f64; 2],
    /// Pick and place: where its grasp point goes.
    pub place: Option<Vector3<f64>>,
    /// Width between the fingers (m).
    pub width_m: f64,
}

impl SceneObject {
    /// The candidate orientation, quaternion `[x, y, z, w]` (`rgf_controller::quat`).
    pub fn quat_xyzw(&self) -> [f64; 4] {
        rgf_controller::quat::from_rotation(&self.rotation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
        [[robot]]
        namespace = "robot1"
        start = [-1.5, 0.0, 0.0]
        object = "cup"
        [[object]]
        name = "cup"
        position = [0.0, 0.0, 0.55]
        approach = [0.0, 0.0, -1.0]
        free_axis = [1.0, 0.0, 0.0]
    "#;

    #[test]
    fn minimal_file_parses_with_defaults() {
        let s = Scenario::from_toml_str(MIN, "min.toml").unwrap();
        assert_eq!(s.duration_s, 30.0);
        let sc = s.instantiate(3);
        assert_eq!(sc.robots[0].start, [-1.5, 0.0, 0.0]);
        let r = sc.objects[0].rotation;
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!((r.column(2) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }

    /// A board with a bottom is the box between its bottom and its top (a shelf's upper
    /// board); a bottom at or above the top is refused, named.
    #[test]
    fn a_board_spans_its_bottom_to_its_top() {
        let board =
            "[[table]]\ncenter = [1.0, 2.0]\nsize = [0.5, 1.2]\nheight = 0.84\nbottom = 0.8";
        let s = Scenario::from_toml_str(&format!("{MIN}\n{board}"), "x.toml").unwrap();
        let t = &s.instantiate(1).tables[0];
        assert!((t.center - Vector3::new(1.0, 2.0, 0.82)).norm() < 1e-12);
        assert!((t.half_extents - Vector3::new(0.25, 0.6, 0.02)).norm() < 1e-12);
        let bad = board.replace("bottom = 0.8", "bottom = 0.9");
        let e = Scenario::from_toml_str(&format!("{MIN}\n{bad}"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("table[0].bottom") && e.contains("x.toml"), "{e}");
    }

    #[test]
    fn errors_name_the_field() {
        let e = Scenario::from_toml_str(&format!("{MIN}\nduraton_s = 3"), "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("duraton_s") && e.contains("x.toml"), "{e}");
        let bad = MIN.replace("object = \"cup\"", "object = \"mug\"");
        let e = Scenario::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mug"), "{e}");
        let bad = MIN.replace("free_axis = [1.0, 0.0, 0.0]", "free_axis = [0.0, 0.0, 1.0]");
        let e = Scenario::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("perpendicular"), "{e}");
        let bad = format!("{MIN}\n[[person]]\npath = [[0.0, 0.0]]\nspeed_mps = 1.0");
        let e = Scenario::from_toml_str(&bad, "x.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("person[0].path"), "{e}");
    }
}
