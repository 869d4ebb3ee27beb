//! Contacts of carried objects (ground truth, scored, not simulated): what an object in a
//! hand touches on its way.
//!
//! The robot does not know the object it holds (its collision model is its own links:
//! docs/held-object-plan.md), so nothing keeps a carried object clear of things. This
//! scoring measures how often that matters: a carried object — the sphere of diameter its
//! `width_m` about its grasp point, as perception reports an object lying still — in
//! contact with a world obstacle (a table, a shelf board, a static sphere, a person), an
//! object lying still, or any collision sphere of another robot. One event per contact
//! start, charged to the robot carrying it. The carrier's own links are not scored (the
//! object sits between its fingers). The pose is the one the simulator moves the object
//! by: rigidly with the tool from the moment the hand reports it held.

use super::knock::{ObjectView, Working};
use super::world::World;
use crate::task::Phase;
use rgf_controller::kinematics::Data;
use rgf_controller::model::Model;
use std::collections::HashSet;

/// One contact start of a carried object.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CarriedContact {
    /// Run time (s).
    pub t: f64,
    /// The scene object carried.
    pub object: usize,
    /// What it touched: `table k`, `sphere k`, `person k` (the world's obstacles),
    /// `object k`, `robot k`.
    pub with: String,
    /// The carrier's task phase then.
    pub phase: Option<Phase>,
}

/// What a carried object can touch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Other {
    Obstacle(usize),
    Object(usize),
    Robot(usize),
}

/// Carried-object contact scoring over a run.
#[derive(Debug, Clone, Default)]
pub(super) struct CarriedContacts {
    /// (object, what) pairs in contact at the last tick.
    touching: HashSet<(usize, Other)>,
    /// Each robot's carried-object contacts, in order.
    pub events: Vec<Vec<CarriedContact>>,
}

impl CarriedContacts {
    pub fn new(n_robots: usize) -> Self {
        Self {
            touching: HashSet::new(),
            events: vec![Vec::new(); n_robots],
        }
    }

    /// One tick at run time `t`: the world's obstacles, the objects, every robot's
    /// kinematics at its measured state and what it works on.
    pub fn tick(
        &mut self,
        t: f64,
        model: &Model<9>,
        world: &World,
        objects: ObjectView<'_>,
        robots: &[(&Data<9>, Working)],
    ) {
        let mut now = HashSet::new();
        for (k, &(c, _)) in objects.pose.iter().enumerate() {
            let Some(carrier) = objects.carried_by[k] else {
                continue;
            };
            let radius = objects.width_m[k] / 2.0;
            // A pair in contact now; an event when it was not at the last tick.
            let mut touch = |other: Other| {
                if now.insert((k, other)) && !self.touching.contains(&(k, other)) {
                    self.events[carrier].push(CarriedContact {
                        t,
                        object: k,
                        with: match other {
                            Other::Obstacle(o_i) => world.obstacle_name(o_i),
                            Other::Object(j) => format!("object {j}"),
                            Other::Robot(r) => format!("robot {r}"),
                        },
                        phase: robots[carrier].1.map(|w| w.1),
                    });
                }
            };
            for (o_i, o) in world.obstacles().enumerate() {
                let d = o.shape.distance(&c);
                if d.core - d.core_radius - radius < 0.0 {
                    touch(Other::Obstacle(o_i));
                }
            }
            for (j, &(p, _)) in objects.pose.iter().enumerate() {
                let lying = objects.carried_by[j].is_none();
                if lying && (p - c).norm() < radius + objects.width_m[j] / 2.0 {
                    touch(Other::Object(j));
                }
            }
            for (r, (kin, _)) in robots.iter().enumerate().filter(|&(r, _)| r != carrier) {
                let hit = model.spheres().iter().any(|s| {
                    let f = kin.frame(s.frame);
                    (f.position + f.rotation * s.center - c).norm() < s.radius + radius
                });
                if hit {
                    touch(Other::Robot(r));
                }
            }
        }
        self.touching = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::Scenario;
    use nalgebra::{Matrix3, SVector, Vector3};
    use rgf_controller::app::Setup;
    use rgf_controller::kinematics;
    use std::path::Path;

    const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

    /// A carried object swept through a table's top and then a lying object: one contact
    /// each at its start, charged to the carrier, none while it stays inside, a new one
    /// after it left and came back; the same sweep with the object lying (not carried)
    /// scores nothing, and the carrier's own spheres never count.
    #[test]
    fn a_carried_object_touching_a_table_or_another_object_is_scored_once_per_contact() {
        let root = Path::new(ROOT);
        let setup = Setup::load(&root.join("deploy/dinova/controller.toml")).unwrap();
        let model = &setup.model;
        let sc = Scenario::load(&root.join("deploy/scenarios/pick-place-one.toml")).unwrap();
        let scene = sc.instantiate(1);
        let world = World::at(&scene, 0.0);
        let table = &scene.tables[0];
        let top = table.center.z + table.half_extents.z;
        let mut kin = Data::new(model);
        kinematics::forward(model, &mut kin, &SVector::zeros(), &SVector::zeros());
        let robots = [(&kin, None)];
        let (w, far) = (
            0.06,
            Vector3::new(table.center.x, table.center.y, top + 1.0),
        );
        let lying = Vector3::new(table.center.x + 0.5, table.center.y, top + 1.0);
        let mut pose = vec![(far, Matrix3::identity()), (lying, Matrix3::identity())];
        let width_m = [w, w];
        let run = |pose: &mut Vec<(Vector3<f64>, Matrix3<f64>)>, carried: Option<usize>| {
            let carried_by = [carried, None];
            let mut c = CarriedContacts::new(1);
            let path = [
                far,
                Vector3::new(table.center.x, table.center.y, top + 0.01), // in the top
                Vector3::new(table.center.x, table.center.y, top),        // still in
                far,
                Vector3::new(table.center.x, table.center.y, top + 0.02), // in again
                lying + Vector3::new(0.03, 0.0, 0.0),                     // on the other object
            ];
            for (i, p) in path.iter().enumerate() {
                pose[0].0 = *p;
                let view = ObjectView {
                    pose,
                    width_m: &width_m,
                    carried_by: &carried_by,
                };
                c.tick(i as f64, model, &world, view, &robots);
            }
            c.events[0].clone()
        };
        let e = run(&mut pose, Some(0));
        let got: Vec<(f64, &str)> = e.iter().map(|e| (e.t, e.with.as_str())).collect();
        assert_eq!(got, [(1.0, "table 0"), (4.0, "table 0"), (5.0, "object 1")]);
        assert!(e.iter().all(|e| e.object == 0));
        assert!(
            run(&mut pose, None).is_empty(),
            "lying objects are knocks' business"
        );
        // Two robots at one pose, the object at a sphere of theirs: robot 1's counts, the
        // carrier's (robot 0) does not.
        let s = model.spheres()[0];
        let f = kin.frame(s.frame);
        pose[0].0 = f.position + f.rotation * s.center;
        let (carried_by, mut c) = ([Some(0), None], CarriedContacts::new(2));
        let view = ObjectView {
            pose: &pose,
            width_m: &width_m,
            carried_by: &carried_by,
        };
        c.tick(0.0, model, &world, view, &[(&kin, None), (&kin, None)]);
        let with: Vec<&str> = c.events[0].iter().map(|e| e.with.as_str()).collect();
        assert!(
            with.contains(&"robot 1") && !with.contains(&"robot 0"),
            "{with:?}"
        );
        assert!(c.events[1].is_empty());
    }
}
