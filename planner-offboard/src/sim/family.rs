//! Scene families: a scenario file's `[family]` section draws a whole layout per seed — the
//! table's size and height, how many robots stand where and facing which way, where each
//! object stands and from which side its candidate approaches, and whether a person stands
//! or paces in the approach — instead of jittering one fixed layout. Only layouts in which
//! every robot can grasp are kept: each draw must have a **witness** per robot, a
//! configuration at its grasp found by sampled inverse kinematics and checked against the
//! exact shapes ([`super::witness`]), independently of the planner. A draw without one is
//! rejected and the next is drawn from the same seed's stream, so seed `s` always gives the
//! same layout.
//!
//! Conventions: the table is axis-aligned with its centre at the origin, long side along
//! world x; the robots' side is the near side (y < 0); "near", "far", "left", "right" name
//! the side of the table a candidate approaches *from* (the approach axis points away from
//! that side, into the object). Every range is `[min, max]`, drawn uniformly; `min = max`
//! fixes a value.

use super::scenario::{ObjectSpec, PersonSpec, RobotSpec, Scenario, Scene, TableSpec};
use super::witness;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rgf_controller::model::Model;
use rgf_hal::config::FileErrors;
use serde::Deserialize;
use std::f64::consts::{FRAC_PI_2, PI};

/// Draws tried per seed before the seed is reported as having no layout with a witness.
pub const MAX_DRAWS: usize = 40;

/// The side of the table a candidate approaches from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The robots' side (y < 0): approach along +y.
    Near,
    /// The opposite side: approach along −y.
    Far,
    /// x < 0: approach along +x.
    Left,
    /// x > 0: approach along −x.
    Right,
}

impl Side {
    /// The approach axis (into the object) of a candidate from this side.
    fn approach(self) -> [f64; 3] {
        match self {
            Side::Near => [0.0, 1.0, 0.0],
            Side::Far => [0.0, -1.0, 0.0],
            Side::Left => [1.0, 0.0, 0.0],
            Side::Right => [-1.0, 0.0, 0.0],
        }
    }
}

/// A person in the approach.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PersonMode {
    /// Nobody.
    None,
    /// Stands still in front of one robot's object, between the robot and the table.
    Standing,
    /// Paces across the approach twice, then stops aside.
    Pacing,
}

/// `[family]`: the ranges a layout is drawn from.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilySpec {
    /// Number of robots, 1..=4.
    pub robots: [usize; 2],
    /// Table length along x (m), 0.6..=4.
    pub table_length_m: [f64; 2],
    /// Table depth along y (m), 0.4..=1.5.
    pub table_depth_m: [f64; 2],
    /// Table height (m), 0.2..=0.9.
    pub table_height_m: [f64; 2],
    /// Distance between neighbouring robots along the near side (m), 0.7..=4 (two chassis
    /// widths at least); the table is made long enough for the row (its length at least
    /// the row's plus 0.4 m, at most 4 m).
    pub robot_spacing_m: [f64; 2],
    /// Base centre to the near edge (m), 0.5..=3.
    pub robot_standoff_m: [f64; 2],
    /// Heading relative to facing the table (rad), within ±π.
    pub robot_heading_rad: [f64; 2],
    /// Grasp point in from the near edge (m), 0.02..=(the smallest depth − 0.02).
    pub object_inset_m: [f64; 2],
    /// Grasp point along x from in front of its robot (m), within ±1 (and kept 5 cm inside
    /// the table's ends).
    pub object_lateral_m: [f64; 2],
    /// Grasp point above the table top (m), 0.02..=0.4.
    pub object_height_m: [f64; 2],
    /// Approach interval about the (vertical) free axis (rad), 0 <= min <= max <= π.
    pub object_angle: [f64; 2],
    /// The sides a candidate may approach from; one is drawn per object.
    pub candidate_sides: Vec<Side>,
    /// A person in the approach, or nobody.
    pub person: PersonMode,
    /// Person's gap to the near edge (m), 0.05..=2.
    #[serde(default = "d_gap")]
    pub person_gap_m: [f64; 2],
}

fn d_gap() -> [f64; 2] {
    [0.2, 0.5]
}

fn check_range(e: &mut FileErrors<'_>, name: &str, r: [f64; 2], lo: f64, hi: f64) {
    e.check(
        r[0].is_finite() && r[1].is_finite() && lo <= r[0] && r[0] <= r[1] && r[1] <= hi,
        format!("family.{name}"),
        format!("[{}, {}]: need {lo} <= min <= max <= {hi}", r[0], r[1]),
    );
}

impl FamilySpec {
    /// Every problem, added to `e`, each naming its field (`family.<key>`).
    pub fn check(&self, e: &mut FileErrors<'_>) {
        let [n0, n1] = self.robots;
        e.check(
            1 <= n0 && n0 <= n1 && n1 <= 4,
            "family.robots",
            format!("[{n0}, {n1}]: need 1 <= min <= max <= 4"),
        );
        check_range(e, "table_length_m", self.table_length_m, 0.6, 4.0);
        check_range(e, "table_depth_m", self.table_depth_m, 0.4, 1.5);
        check_range(e, "table_height_m", self.table_height_m, 0.2, 0.9);
        check_range(e, "robot_spacing_m", self.robot_spacing_m, 0.7, 4.0);
        let row = (self.robots[1].max(1) - 1) as f64 * self.robot_spacing_m[1];
        e.check(
            row + 0.4 <= 4.0,
            "family.robot_spacing_m",
            format!(
                "{} robots {} m apart need a table over 4 m",
                self.robots[1], self.robot_spacing_m[1]
            ),
        );
        check_range(e, "robot_standoff_m", self.robot_standoff_m, 0.5, 3.0);
        check_range(e, "robot_heading_rad", self.robot_heading_rad, -PI, PI);
        let depth = self.table_depth_m[0] - 0.02;
        check_range(e, "object_inset_m", self.object_inset_m, 0.02, depth);
        check_range(e, "object_lateral_m", self.object_lateral_m, -1.0, 1.0);
        check_range(e, "object_height_m", self.object_height_m, 0.02, 0.4);
        check_range(e, "object_angle", self.object_angle, 0.0, PI);
        check_range(e, "person_gap_m", self.person_gap_m, 0.05, 2.0);
        e.check(
            !self.candidate_sides.is_empty(),
            "family.candidate_sides",
            "must name at least one side",
        );
    }

    /// One layout drawn from `rng` as a fixed scenario (with `base`'s name, duration and
    /// success tolerances, and no jitter of its own).
    fn layout(&self, base: &Scenario, rng: &mut ChaCha8Rng) -> Scenario {
        let u = |rng: &mut ChaCha8Rng, r: [f64; 2]| {
            if r[1] > r[0] {
                rng.random_range(r[0]..r[1])
            } else {
                r[0]
            }
        };
        let n = rng.random_range(self.robots[0]..=self.robots[1]);
        let spacing = u(rng, self.robot_spacing_m);
        let (depth, height) = (u(rng, self.table_depth_m), u(rng, self.table_height_m));
        let row = spacing * (n as f64 - 1.0);
        let length = u(rng, self.table_length_m).max(row + 0.4).min(4.0);
        let near = -0.5 * depth;
        let mut robots = Vec::with_capacity(n);
        let mut objects = Vec::with_capacity(n);
        for i in 0..n {
            let x = -0.5 * row + spacing * i as f64;
            let standoff = u(rng, self.robot_standoff_m);
            let heading = FRAC_PI_2 + u(rng, self.robot_heading_rad);
            let name = format!("object{}", i + 1);
            robots.push(RobotSpec {
                namespace: format!("robot{}", i + 1),
                start: [x, near - standoff, heading],
                arm: None,
                object: name.clone(),
                then: Vec::new(),
            });
            let inset = u(rng, self.object_inset_m);
            let lateral = u(rng, self.object_lateral_m);
            let ox = (x + lateral).clamp(-0.5 * length + 0.05, 0.5 * length - 0.05);
            let side = self.candidate_sides[rng.random_range(0..self.candidate_sides.len())];
            objects.push(ObjectSpec {
                name,
                position: [ox, near + inset, height + u(rng, self.object_height_m)],
                approach: side.approach(),
                free_axis: [0.0, 0.0, 1.0],
                angle: self.object_angle,
                place: None,
                width_m: 0.04,
            });
        }
        let people = match self.person {
            PersonMode::None => Vec::new(),
            mode => {
                let k = rng.random_range(0..n);
                let ox = objects[k].position[0];
                let y = near - u(rng, self.person_gap_m) - 0.25;
                let stand = mode == PersonMode::Standing;
                // Standing: zero laps, at the first waypoint (the shipped scenes' convention).
                let path = if stand {
                    vec![[ox, y], [ox, y - 0.1]]
                } else {
                    vec![[ox - 1.5, y], [ox + 1.5, y], [ox - 1.5, y], [ox - 2.5, y]]
                };
                vec![PersonSpec {
                    path,
                    speed_mps: 0.8,
                    closed: false,
                    laps: if stand { 0.0 } else { 1.0 },
                    start_delay_s: if stand { 0.0 } else { u(rng, [0.0, 3.0]) },
                    radius: 0.25,
                    height: 1.7,
                    shape: Default::default(),
                }]
            }
        };
        Scenario {
            name: base.name.clone(),
            description: base.description.clone(),
            duration_s: base.duration_s,
            success: base.success.clone(),
            randomize: Default::default(),
            family: None,
            robots,
            tables: vec![TableSpec {
                center: [0.0, 0.0],
                size: [length, depth],
                height,
                bottom: 0.0,
                yaw: 0.0,
            }],
            objects,
            people,
            spheres: Vec::new(),
        }
    }

    /// The layout of `seed`: the first draw of the seed's stream in which every robot starts
    /// clear of everything (its arm at `arm0`, hal.toml's mock start) and has a witness grasp. An error says the family gave no such
    /// layout in [`MAX_DRAWS`] draws.
    pub fn draw(
        &self,
        base: &Scenario,
        model: &Model<9>,
        arm0: [f64; 6],
        seed: u64,
    ) -> Result<Scene, String> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xFA31_17D2_A3E5);
        for _ in 0..MAX_DRAWS {
            let fixed = self.layout(base, &mut rng);
            // A drawn layout that a scenario file could not hold is a bug in the draw, not
            // a layout to skip.
            fixed
                .validate(&format!("{} (the layout of seed {seed})", base.name))
                .map_err(|e| e.to_string())?;
            let mut scene = fixed.instantiate(seed);
            if let Some(w) = witness::for_scene(model, &scene, arm0, &mut rng) {
                scene.witnesses = w;
                return Ok(scene);
            }
        }
        Err(format!(
            "family {}: seed {seed}: no layout with a witness grasp for every robot in {MAX_DRAWS} draws",
            base.name
        ))
    }
}
