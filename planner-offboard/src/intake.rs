//! Obstacle intake: every world shape the robot is told about, as the NLP's sphere model.
//!
//! The grasp NLP keeps its collision links clear of spheres ([`crate::problem::Obstacle`]);
//! perception sends spheres, capsules, boxes and planes (`rgf_msgs/Obstacle`, checked and
//! converted once by the controller's [`rgf_controller::ros::convert::obstacle`], the same
//! conversion the robot's fabric gets). [`spheres_of`] turns one into spheres:
//!
//! | shape | spheres |
//! |---|---|
//! | sphere | itself |
//! | capsule | `n + 1` along the axis, `n = ⌈length / max(r, 5 cm)⌉ ≤ 8`, each of the capsule's radius |
//! | box | a grid *inside* the box (see below) |
//! | plane | a 3 × 3 patch of 1 m spheres behind it around the robot; a floor is left to the fabric |
//!
//! **Boxes, with their full extent.** Radius `r = clamp(min half extent, 5 cm, 40 cm)`, centres
//! on a grid over the box shrunk by `r` on every side, spaced at most `r` (so the top face sags
//! at most `r(1 − √3/2)` ≈ 13 % of `r` between centres) unless that takes more than
//! [`MAX_BOX_SPHERES`], when the longest axis gets fewer (the shipped 1.2 × 0.7 × 0.42 m
//! table: 4 × 3 spheres of 0.21 m spaced 0.26 × 0.14 m, the top seen at most 6.1 cm low, at
//! the middle of a grid cell; the NLP's cost grows with its spheres). The
//! spheres lie inside the box, so a table top is seen at its height by the wrist (not only at
//! the floor by the chassis) and a planned approach is never pushed off by a phantom
//! bulge; what the inscribed model misses — the rounded-off edges, up to `r(√2 − 1)`
//! per edge — is the fabric's, which sees the exact box.
//!
//! **Moving obstacles** get the protective radius of [`crate::separation`] on every sphere.
//!
//! **Planes.** A plane whose normal is within 30° of straight up lies under the robot (the
//! floor): the planner's chassis sphere would always intersect it, so it is left to the
//! fabric and counted. Any other plane (a wall) is a 3 × 3 patch of 1 m spheres tangent to it
//! from behind, centred on the robot's base projected onto it (dips of 13 cm between
//! centres; the fabric has the exact plane).

use crate::problem::Obstacle as Sphere;
use crate::separation;
use nalgebra::Vector3;
use rgf_controller::fabrics::{Obstacle, Shape};

/// At most this many spheres per box.
pub const MAX_BOX_SPHERES: usize = 12;
/// Radius of the spheres of a wall patch (m).
pub const PLANE_SPHERE_R: f64 = 1.0;

/// What became of one obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intake {
    /// This many spheres were added.
    Spheres(usize),
    /// A floor-like plane: left to the fabric.
    LeftToFabric,
}

/// Why an obstacle could not be taken in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum IntakeError {
    /// A non-finite number, a negative size or horizon.
    #[error("non-finite or negative value")]
    Invalid,
}

fn push(
    out: &mut Vec<Sphere>,
    c: Vector3<f64>,
    r: f64,
    v: [f64; 3],
    horizon_s: f64,
) -> Result<(), IntakeError> {
    if !c.iter().all(|x| x.is_finite()) {
        return Err(IntakeError::Invalid);
    }
    let radius = separation::protective_radius(r, v, horizon_s).ok_or(IntakeError::Invalid)?;
    out.push(Sphere {
        center: [c.x, c.y, c.z],
        radius,
    });
    Ok(())
}

/// Grid counts per box axis for half extents `h` and sphere radius `r`.
fn box_grid(h: &Vector3<f64>, r: f64) -> [usize; 3] {
    let mut n = [1usize; 3];
    for k in 0..3 {
        let e = (h[k] - r).max(0.0);
        if e > 0.0 {
            // Capped before the cast: a huge box (1e300 m) must not overflow the count.
            n[k] = (2.0 * e / r).ceil().min(MAX_BOX_SPHERES as f64) as usize + 1;
        }
    }
    while n.iter().product::<usize>() > MAX_BOX_SPHERES {
        let k = (0..3).max_by_key(|&k| n[k]).unwrap_or(0);
        n[k] -= 1;
    }
    n
}

/// Appends the planner spheres of `o` to `out` (see the module doc); `near` is the robot's
/// base position (world, m), used for planes only.
pub fn spheres_of(
    o: &Obstacle,
    horizon_s: f64,
    near: Vector3<f64>,
    out: &mut Vec<Sphere>,
) -> Result<Intake, IntakeError> {
    let v = [o.velocity.x, o.velocity.y, o.velocity.z];
    let before = out.len();
    match o.shape {
        Shape::Sphere { center, radius } => push(out, center, radius, v, horizon_s)?,
        Shape::Capsule { a, b, radius } => {
            let n = (((b - a).norm() / radius.max(0.05)).ceil() as usize).clamp(1, 8);
            for i in 0..=n {
                push(
                    out,
                    a + (b - a) * (i as f64 / n as f64),
                    radius,
                    v,
                    horizon_s,
                )?;
            }
        }
        Shape::Box {
            center,
            rotation,
            half_extents: h,
        } => {
            let r = h.min().clamp(0.05, 0.4);
            let n = box_grid(&h, r);
            let at = |k: usize, i: usize| {
                let e = (h[k] - r).max(0.0);
                if n[k] == 1 {
                    0.0
                } else {
                    -e + 2.0 * e * i as f64 / (n[k] - 1) as f64
                }
            };
            for i in 0..n[0] {
                for j in 0..n[1] {
                    for k in 0..n[2] {
                        let local = Vector3::new(at(0, i), at(1, j), at(2, k));
                        push(out, center + rotation * local, r, v, horizon_s)?;
                    }
                }
            }
        }
        Shape::Plane { normal, offset } => {
            if normal.z > 30f64.to_radians().cos() {
                return Ok(Intake::LeftToFabric);
            }
            let foot = near - normal * (normal.dot(&near) + offset);
            let u = normal
                .cross(&Vector3::z())
                .try_normalize(1e-9)
                .unwrap_or(Vector3::x());
            let w = normal.cross(&u);
            for i in -1..=1 {
                for j in -1..=1 {
                    let c = foot - normal * PLANE_SPHERE_R
                        + (u * i as f64 + w * j as f64) * PLANE_SPHERE_R;
                    push(out, c, PLANE_SPHERE_R, v, horizon_s)?;
                }
            }
        }
    }
    Ok(Intake::Spheres(out.len() - before))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(h: [f64; 3]) -> Obstacle {
        Obstacle::fixed(Shape::Box {
            center: Vector3::new(1.5, 0.0, h[2]),
            rotation: *nalgebra::Rotation3::from_euler_angles(0.0, 0.0, 0.4).matrix(),
            half_extents: Vector3::from(h),
        })
    }

    /// Independent check of the box model: every sphere lies inside the exact box, and over
    /// the inner part of the top face (the box shrunk by the sphere radius) the top is seen
    /// within `max_sag` of its height, probed on a grid.
    fn check_box(h: [f64; 3], max_sag: f64) {
        let t = table(h);
        let mut out = Vec::new();
        let n = spheres_of(&t, 0.0, Vector3::zeros(), &mut out).unwrap();
        assert_eq!(n, Intake::Spheres(out.len()));
        assert!(
            out.len() <= MAX_BOX_SPHERES && out.len() >= 4,
            "{}",
            out.len()
        );
        for s in &out {
            let d = t.shape.distance(&Vector3::from(s.center));
            // Inside: the centre is at least the radius deep (signed distance ≤ −r).
            assert!(
                d.core - d.core_radius <= -s.radius + 1e-9,
                "{s:?} sticks out"
            );
        }
        let Shape::Box {
            center, rotation, ..
        } = t.shape
        else {
            unreachable!()
        };
        let r = out[0].radius;
        let (ex, ey) = (h[0] - r, h[1] - r);
        for i in 0..=10 {
            for j in 0..=10 {
                let (x, y) = (ex * (i as f64 / 5.0 - 1.0), ey * (j as f64 / 5.0 - 1.0));
                let top = center + rotation * Vector3::new(x, y, h[2]);
                // Highest sphere surface over this point of the top face.
                let seen = out
                    .iter()
                    .filter_map(|s| {
                        let c = Vector3::from(s.center);
                        let dxy = ((top - c) - Vector3::z() * (top - c).z).norm();
                        (dxy < s.radius).then(|| c.z + (s.radius * s.radius - dxy * dxy).sqrt())
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!(seen >= top.z - max_sag, "top at {top:?} seen at {seen}");
            }
        }
    }

    #[test]
    fn box_spheres_lie_inside_and_see_the_top() {
        // A 1.2 x 0.8 x 0.75 m table: 6 spheres of 0.375 m, sag under 2 cm.
        check_box([0.6, 0.4, 0.375], 0.02);
        // The shipped scenes' 1.2 x 0.7 x 0.42 m table: 12 spheres of 0.21 m spaced
        // 0.26 x 0.14 m; at a cell's middle r - sqrt(r^2 - 0.13^2 - 0.07^2) = 6.06 cm.
        check_box([0.6, 0.35, 0.21], 0.0607);
    }

    #[test]
    fn a_huge_box_gets_its_capped_spheres_without_overflow() {
        // Found by fuzzing: half extents of 1e300 m overflowed the grid count.
        let o = Obstacle::fixed(Shape::Box {
            center: Vector3::zeros(),
            rotation: nalgebra::Matrix3::identity(),
            half_extents: Vector3::new(1e300, 1.0, 1.0),
        });
        let mut out = Vec::new();
        spheres_of(&o, 2.0, Vector3::zeros(), &mut out).unwrap();
        assert!(
            !out.is_empty() && out.len() <= MAX_BOX_SPHERES,
            "{}",
            out.len()
        );
    }

    #[test]
    fn moving_shapes_grow_and_bad_values_are_refused() {
        let mut o = Obstacle::fixed(Shape::Capsule {
            a: Vector3::new(1.0, 1.0, 0.2),
            b: Vector3::new(1.0, 1.0, 1.6),
            radius: 0.2,
        });
        o.velocity = Vector3::new(0.6, 0.8, 0.0);
        let mut out = Vec::new();
        spheres_of(&o, 2.0, Vector3::zeros(), &mut out).unwrap();
        assert!(out.len() == 8 && out.iter().all(|s| (s.radius - 2.2).abs() < 1e-12));
        o.velocity.x = f64::NAN;
        assert_eq!(
            spheres_of(&o, 2.0, Vector3::zeros(), &mut Vec::new()),
            Err(IntakeError::Invalid)
        );
    }

    #[test]
    fn floor_is_left_to_the_fabric_and_a_wall_is_a_patch_behind_it() {
        let floor = Obstacle::fixed(Shape::Plane {
            normal: Vector3::z(),
            offset: 0.0,
        });
        let mut out = Vec::new();
        let near = Vector3::new(0.5, 0.2, 0.3);
        assert_eq!(
            spheres_of(&floor, 0.0, near, &mut out),
            Ok(Intake::LeftToFabric)
        );
        assert!(out.is_empty());
        // A wall at x = 2 facing −x (free side x < 2): n = (−1, 0, 0), offset 2.
        let wall = Obstacle::fixed(Shape::Plane {
            normal: -Vector3::x(),
            offset: 2.0,
        });
        spheres_of(&wall, 0.0, near, &mut out).unwrap();
        assert_eq!(out.len(), 9);
        for s in &out {
            // Behind the wall and tangent to it: centre at x = 2 + R.
            assert!((s.center[0] - (2.0 + PLANE_SPHERE_R)).abs() < 1e-12);
        }
        // The patch is centred on the robot's projection onto the wall.
        let cy: f64 = out.iter().map(|s| s.center[1]).sum::<f64>() / 9.0;
        let cz: f64 = out.iter().map(|s| s.center[2]).sum::<f64>() / 9.0;
        assert!((cy - near.y).abs() < 1e-12 && (cz - near.z).abs() < 1e-12);
    }
}
