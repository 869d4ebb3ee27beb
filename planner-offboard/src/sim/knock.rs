//! Knocks: an object lying on a table touched by a robot (ground truth, scored, not
//! simulated: the object stays where it lies, no physics moves it).
//!
//! An object is a sphere of diameter its `width_m` about its grasp point (it sits between
//! the fingers). A knock is the onset of an overlap between it, while no robot carries it,
//! and a collision sphere of any robot — except the hand's spheres (the ones rigid with the
//! tool: the same joints move them as move the tool frame) of the robot whose current job
//! is that object, while that job's phase touches it by design (Grasp, Close, Open,
//! Retreat). Its other links touching it are knocks, as is any other robot's. One knock
//! per contact start (the hand's, or the other links'), charged to the robot that touched;
//! a hand contact begun by design stays so until it ends.

use crate::task::Phase;
use nalgebra::{Matrix3, Vector3};
use rgf_controller::kinematics::Data;
use rgf_controller::model::Model;

/// Knock counting over a run.
#[derive(Debug, Clone)]
pub(super) struct Knocks {
    /// Per (object, robot): its hand's spheres, and its other spheres, overlapping the
    /// object at the last tick.
    touching: Vec<(bool, bool)>,
    /// Per model sphere: rigid with the tool.
    hand: Vec<bool>,
    /// Each robot's knocks, in order (for the run's JSON: what was touched, by what, when).
    pub events: Vec<Vec<Knock>>,
}

/// One knock.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Knock {
    /// Run time (s).
    pub t: f64,
    /// The scene object touched.
    pub object: usize,
    /// The robot's task phase then (`None`: no task, or every job ended).
    pub phase: Option<Phase>,
    /// Only its hand's spheres began the contact (else another link's, the hand's too or
    /// not).
    pub hand: bool,
}

/// The objects as knock scoring sees them.
#[derive(Debug, Clone, Copy)]
pub(super) struct ObjectView<'a> {
    /// Grasp point and frame (world).
    pub pose: &'a [(Vector3<f64>, Matrix3<f64>)],
    /// Width between the fingers (m).
    pub width_m: &'a [f64],
    /// Which robot carries it.
    pub carried_by: &'a [Option<usize>],
}

/// What a robot is doing to which object: its current job's scene object and phase.
pub(super) type Working = Option<(usize, Phase)>;

impl Knocks {
    pub fn new(model: &Model<9>, n_objects: usize, n_robots: usize) -> Self {
        // The controller's hand (`fabrics/touch.rs`): the spheres its touch may exempt.
        let hand: Vec<bool> = (0..model.spheres().len())
            .map(|i| model.is_hand_sphere(i))
            .collect();
        Self {
            touching: vec![(false, false); n_objects * n_robots],
            hand,
            events: vec![Vec::new(); n_robots],
        }
    }

    /// Knocks by each robot.
    #[cfg(test)]
    fn counts(&self) -> Vec<u32> {
        self.events.iter().map(|e| e.len() as u32).collect()
    }

    /// One tick at run time `t`: the objects (grasp point, width, carried) and each robot's kinematics at
    /// its measured state and what it works on. A knock is a contact's start — of the
    /// hand's spheres (unless the robot works on the object in a phase that touches it:
    /// then that hand contact is by design until it ends), or of any other sphere — while
    /// no one carries the object; both starting on one tick count once.
    pub fn tick(
        &mut self,
        t: f64,
        model: &Model<9>,
        objects: ObjectView<'_>,
        robots: &[(&Data<9>, Working)],
    ) {
        let ObjectView {
            pose,
            width_m,
            carried_by,
        } = objects;
        for (k, &(centre, _)) in pose.iter().enumerate() {
            let radius = width_m[k] / 2.0;
            for (r, (kin, working)) in robots.iter().enumerate() {
                let own = matches!(
                    working,
                    Some((o, Phase::Grasp | Phase::Close | Phase::Open | Phase::Retreat)) if *o == k
                );
                let (mut hand_in, mut body_in) = (false, false);
                for (s, spec) in model.spheres().iter().enumerate() {
                    let f = kin.frame(spec.frame);
                    let p = f.position + f.rotation * spec.center;
                    if (p - centre).norm() < spec.radius + radius {
                        if self.hand[s] {
                            hand_in = true;
                        } else {
                            body_in = true;
                        }
                    }
                }
                let n_robots = self.events.len();
                let slot = &mut self.touching[k * n_robots + r];
                let body_knock = body_in && !slot.1;
                let hand_knock = hand_in && !slot.0 && !own;
                *slot = (hand_in, body_in);
                if (body_knock || hand_knock) && carried_by[k].is_none() {
                    self.events[r].push(Knock {
                        t,
                        object: k,
                        phase: working.map(|w| w.1),
                        hand: hand_knock && !body_knock,
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SVector;
    use rgf_controller::kinematics;

    struct Objects {
        pose: Vec<(Vector3<f64>, Matrix3<f64>)>,
        carried_by: Vec<Option<usize>>,
        width_m: Vec<f64>,
    }

    impl Objects {
        fn view(&self) -> ObjectView<'_> {
            ObjectView {
                pose: &self.pose,
                width_m: &self.width_m,
                carried_by: &self.carried_by,
            }
        }
    }

    fn model() -> Model<9> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/robot.toml");
        Model::load(std::path::Path::new(path)).unwrap()
    }

    #[test]
    fn the_hand_on_its_own_target_is_no_knock_anything_else_is() {
        let m = model();
        let mut kin = Data::new(&m);
        kinematics::forward(&m, &mut kin, &SVector::zeros(), &SVector::zeros());
        // The hand's spheres are the gripper's: rigid with the tool, none of the arm's.
        let k = Knocks::new(&m, 1, 1);
        let hand_frames: Vec<&str> = m
            .spheres()
            .iter()
            .zip(&k.hand)
            .filter(|(_, h)| **h)
            .map(|(s, _)| m.frames()[s.frame].name.as_str())
            .collect();
        assert!(!hand_frames.is_empty());
        assert!(
            hand_frames.iter().all(|f| *f == "gripper_base_link"),
            "{hand_frames:?}"
        );
        let tool = *kin.frame_position(m.ee_frame());
        let object = |at: Vector3<f64>| Objects {
            pose: vec![(at, Matrix3::identity())],
            carried_by: vec![None],
            width_m: vec![0.04],
        };
        let at_tool = object(tool);
        // Grasping it: no knock, however long it lasts.
        let mut k = Knocks::new(&m, 1, 1);
        for _ in 0..3 {
            k.tick(0.0, &m, at_tool.view(), &[(&kin, Some((0, Phase::Grasp)))]);
        }
        assert_eq!(k.counts(), [0]);
        // … nor when the phase moves on while the fingers still touch it.
        k.tick(
            0.0,
            &m,
            at_tool.view(),
            &[(&kin, Some((1, Phase::Approach)))],
        );
        assert_eq!(k.counts(), [0]);
        // The same contact while working on another object, or approaching: one knock per
        // contact (though the object touches several hand spheres), again after a let-go.
        let away = object(tool + Vector3::new(0.0, 0.0, 5.0));
        for working in [Some((1, Phase::Grasp)), Some((0, Phase::Approach)), None] {
            let mut k = Knocks::new(&m, 1, 1);
            k.tick(0.0, &m, at_tool.view(), &[(&kin, working)]);
            k.tick(0.0, &m, at_tool.view(), &[(&kin, working)]);
            assert_eq!(k.counts(), [1], "{working:?}");
            k.tick(0.0, &m, away.view(), &[(&kin, working)]);
            k.tick(0.0, &m, at_tool.view(), &[(&kin, working)]);
            assert_eq!(k.counts(), [2], "{working:?}");
            let e: Vec<_> = k.events[0]
                .iter()
                .map(|e| (e.object, e.phase, e.hand))
                .collect();
            let phase = working.map(|w| w.1);
            assert_eq!(e, [(0, phase, true), (0, phase, true)]);
        }
        // The hand on its target by design, then a wrist sphere reaching it too (an object
        // wide enough): a knock, though the hand touched first.
        let wrist = m
            .spheres()
            .iter()
            .position(|s| m.frames()[s.frame].name == "upper_wrist_link")
            .unwrap();
        let spec = &m.spheres()[wrist];
        let f = kin.frame(spec.frame);
        let wrist_at = f.position + f.rotation * spec.center;
        let reach = (wrist_at - tool).norm() + 0.01;
        let small = object(tool);
        let mut wide = object(tool);
        wide.width_m[0] = 2.0 * reach;
        let mut k = Knocks::new(&m, 1, 1);
        k.tick(0.0, &m, small.view(), &[(&kin, Some((0, Phase::Grasp)))]);
        assert_eq!(k.counts(), [0]);
        k.tick(0.0, &m, wide.view(), &[(&kin, Some((0, Phase::Grasp)))]);
        assert_eq!(k.counts(), [1], "the wrist's contact is a knock");
        let e = k.events[0][0];
        assert_eq!((e.object, e.phase, e.hand), (0, Some(Phase::Grasp), false));
        // Carried: no knock. Far away: no knock.
        let mut carried = object(tool);
        carried.carried_by[0] = Some(0);
        let mut k = Knocks::new(&m, 1, 1);
        k.tick(0.0, &m, carried.view(), &[(&kin, None)]);
        let far = object(tool + Vector3::new(0.0, 0.0, 5.0));
        k.tick(0.0, &m, far.view(), &[(&kin, None)]);
        assert_eq!(k.counts(), [0]);
    }
}
