//! Obstacles in the world frame and the distance from a point to each, with the local
//! curvature of that distance (its Hessian in the point) so collision leaves get an exact
//! J̇q̇. Obstacles translate: velocity and acceleration are runtime inputs (relative
//! formulation), rotation rates are not modelled.

use nalgebra::{Matrix3, Vector3};

/// The obstacle's shape, in world coordinates (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A ball.
    Sphere {
        /// Centre.
        center: Vector3<f64>,
        /// Radius.
        radius: f64,
    },
    /// An oriented box (tables): `rotation` maps box axes to world.
    Box {
        /// Centre.
        center: Vector3<f64>,
        /// Box-to-world rotation.
        rotation: Matrix3<f64>,
        /// Half extents along the box axes.
        half_extents: Vector3<f64>,
    },
    /// The half-space n·p + offset ≥ 0 is free (floor, walls); `normal` is unit.
    Plane {
        /// Unit normal pointing into free space.
        normal: Vector3<f64>,
        /// Offset.
        offset: f64,
    },
    /// Points within `radius` of the segment a–b (people, poles, cylinders).
    Capsule {
        /// One end of the axis.
        a: Vector3<f64>,
        /// The other end.
        b: Vector3<f64>,
        /// Radius.
        radius: f64,
    },
}

/// An obstacle: shape plus its translational motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Shape at the current time.
    pub shape: Shape,
    /// Velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Acceleration (m/s²).
    pub acceleration: Vector3<f64>,
}

impl Obstacle {
    /// A static obstacle.
    pub fn fixed(shape: Shape) -> Self {
        Self {
            shape,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }
    }

    /// Whether every number is finite and every size valid.
    pub fn is_valid(&self) -> bool {
        let f3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        let shape_ok = match &self.shape {
            Shape::Sphere { center, radius } => f3(center) && radius.is_finite() && *radius >= 0.0,
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => {
                f3(center)
                    && rotation.iter().all(|x| x.is_finite())
                    && half_extents.iter().all(|h| h.is_finite() && *h >= 0.0)
            }
            Shape::Plane { normal, offset } => {
                f3(normal) && offset.is_finite() && (normal.norm() - 1.0).abs() < 1e-6
            }
            Shape::Capsule { a, b, radius } => {
                f3(a) && f3(b) && radius.is_finite() && *radius >= 0.0
            }
        };
        shape_ok && f3(&self.velocity) && f3(&self.acceleration)
    }
}

/// Local shape of the distance field at the query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Curvature {
    /// Closest feature is a point: Hessian (I − n nᵀ)/D.
    Point,
    /// Closest feature is a line with unit direction u: Hessian (I − n nᵀ − u uᵀ)/D.
    Line(Vector3<f64>),
    /// Closest feature is a plane: zero Hessian.
    Flat,
}

/// Distance from a point to an obstacle's core.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distance {
    /// Distance to the core (centre, axis, box surface, plane), signed: negative inside a
    /// box or behind a plane (m).
    pub core: f64,
    /// The core's radius (sphere, capsule), 0 otherwise (m).
    pub core_radius: f64,
    /// Unit gradient of `core` in the point.
    pub normal: Vector3<f64>,
    /// Local curvature.
    pub curvature: Curvature,
    /// Whether this distance is measured the reference's normalized way where asked
    /// (spheres only; other shapes always use metric distance).
    pub is_sphere: bool,
}

impl Distance {
    /// Signed distance to the shape's surface (core distance minus core radius, m).
    #[inline]
    pub fn surface(&self) -> f64 {
        self.core - self.core_radius
    }

    /// ḋᵀ H ḋ: the second-order term of the distance along the relative velocity ḋ.
    #[inline]
    pub fn curvature_term(&self, dd: &Vector3<f64>) -> f64 {
        if self.core <= 0.0 {
            return 0.0;
        }
        let n_dd = self.normal.dot(dd);
        match self.curvature {
            Curvature::Point => (dd.norm_squared() - n_dd * n_dd) / self.core,
            Curvature::Line(u) => {
                let u_dd = u.dot(dd);
                (dd.norm_squared() - n_dd * n_dd - u_dd * u_dd) / self.core
            }
            Curvature::Flat => 0.0,
        }
    }
}

/// Any unit vector: a fallback normal when the point sits on the core.
const UP: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

fn point_distance(d: Vector3<f64>, core_radius: f64, is_sphere: bool) -> Distance {
    let n = d.norm();
    Distance {
        core: n,
        core_radius,
        normal: if n > 0.0 { d / n } else { UP },
        curvature: Curvature::Point,
        is_sphere,
    }
}

/// The point of segment a–b nearest `p`: (its parameter t ∈ [0, 1], the segment b − a and
/// its squared length).
#[inline]
fn segment_nearest(
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
) -> (f64, Vector3<f64>, f64) {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (t, ab, len2)
}

/// `p` in a box's frame, and that point clamped into the box (equal when inside).
#[inline]
fn box_local(
    p: &Vector3<f64>,
    center: &Vector3<f64>,
    rotation: &Matrix3<f64>,
    half_extents: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let local = rotation.transpose() * (p - center);
    let clamped = Vector3::from_fn(|i, _| local[i].clamp(-half_extents[i], half_extents[i]));
    (local, clamped)
}

impl Shape {
    /// The same shape moved by `d` (m); a plane is unbounded and stays where it is.
    pub fn translated(&self, d: &Vector3<f64>) -> Shape {
        match *self {
            Shape::Sphere { center, radius } => Shape::Sphere {
                center: center + d,
                radius,
            },
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => Shape::Box {
                center: center + d,
                rotation,
                half_extents,
            },
            Shape::Capsule { a, b, radius } => Shape::Capsule {
                a: a + d,
                b: b + d,
                radius,
            },
            p @ Shape::Plane { .. } => p,
        }
    }

    /// Signed distance from world point `p` to this shape's surface (m): exactly
    /// `self.distance(p).surface()`, without the normal and curvature (the braking
    /// governor needs only this, hundreds of times a tick).
    pub fn surface_distance(&self, p: &Vector3<f64>) -> f64 {
        match self {
            Shape::Sphere { center, radius } => (p - center).norm() - radius,
            Shape::Plane { normal, offset } => normal.dot(p) + offset,
            Shape::Capsule { a, b, radius } => {
                let (t, ab, _) = segment_nearest(p, a, b);
                (p - (a + ab * t)).norm() - radius
            }
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => {
                let (local, clamped) = box_local(p, center, rotation, half_extents);
                if local == clamped {
                    // Inside: minus the depth below the nearest face.
                    let depth = (0..3)
                        .map(|i| half_extents[i] - local[i].abs())
                        .fold(f64::INFINITY, f64::min);
                    return -depth;
                }
                (rotation * (local - clamped)).norm()
            }
        }
    }

    /// Distance from world point `p` to this shape's core.
    pub fn distance(&self, p: &Vector3<f64>) -> Distance {
        match self {
            Shape::Sphere { center, radius } => point_distance(p - center, *radius, true),
            Shape::Plane { normal, offset } => Distance {
                core: normal.dot(p) + offset,
                core_radius: 0.0,
                normal: *normal,
                curvature: Curvature::Flat,
                is_sphere: false,
            },
            Shape::Capsule { a, b, radius } => {
                let (t, ab, len2) = segment_nearest(p, a, b);
                let mut dist = point_distance(p - (a + ab * t), *radius, false);
                if t > 0.0 && t < 1.0 {
                    dist.curvature = Curvature::Line(ab / len2.sqrt());
                }
                dist
            }
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => {
                let (local, clamped) = box_local(p, center, rotation, half_extents);
                let outside: [bool; 3] = std::array::from_fn(|i| local[i] != clamped[i]);
                let n_out = outside.iter().filter(|&&o| o).count();
                if n_out == 0 {
                    // Inside: the nearest face, negative distance.
                    let (mut axis, mut depth) = (0, f64::INFINITY);
                    for i in 0..3 {
                        let d = half_extents[i] - local[i].abs();
                        if d < depth {
                            depth = d;
                            axis = i;
                        }
                    }
                    let mut n = Vector3::zeros();
                    n[axis] = if local[axis] >= 0.0 { 1.0 } else { -1.0 };
                    return Distance {
                        core: -depth,
                        core_radius: 0.0,
                        normal: rotation * n,
                        curvature: Curvature::Flat,
                        is_sphere: false,
                    };
                }
                let d_local = local - clamped;
                let mut dist = point_distance(rotation * d_local, 0.0, false);
                dist.curvature = match n_out {
                    1 => Curvature::Flat,
                    2 => {
                        let free = (0..3).find(|&i| !outside[i]).unwrap_or(0);
                        Curvature::Line(rotation.column(free).into_owned())
                    }
                    _ => Curvature::Point,
                };
                dist
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;
    use proptest::prelude::*;

    fn shapes() -> Vec<Shape> {
        let rot = *Rotation3::from_euler_angles(0.3, -0.2, 0.9).matrix();
        vec![
            Shape::Sphere {
                center: Vector3::new(0.2, -0.1, 0.5),
                radius: 0.2,
            },
            Shape::Box {
                center: Vector3::new(0.0, 0.3, 0.4),
                rotation: rot,
                half_extents: Vector3::new(0.4, 0.2, 0.05),
            },
            Shape::Plane {
                normal: Vector3::new(0.0, 0.6, 0.8),
                offset: -0.1,
            },
            Shape::Capsule {
                a: Vector3::new(-0.5, 0.0, 0.0),
                b: Vector3::new(0.5, 0.2, 1.7),
                radius: 0.25,
            },
        ]
    }

    /// Surface distance (core − core radius) by brute force for boxes: an independent
    /// formula, the norm of the outside part in box coordinates.
    fn box_distance_brute(
        p: &Vector3<f64>,
        c: &Vector3<f64>,
        r: &Matrix3<f64>,
        h: &Vector3<f64>,
    ) -> f64 {
        let l = r.transpose() * (p - c);
        let q = Vector3::from_fn(|i, _| (l[i].abs() - h[i]).max(0.0));
        let inside = (0..3)
            .map(|i| l[i].abs() - h[i])
            .fold(f64::NEG_INFINITY, f64::max)
            .min(0.0);
        q.norm() + inside
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 500, failure_persistence: None, ..ProptestConfig::default() })]
        /// The gradient and Hessian term match central differences of the distance.
        #[test]
        fn gradient_and_curvature_match_finite_differences(
            p in proptest::array::uniform3(-1.5f64..1.5),
            v in proptest::array::uniform3(-1.0f64..1.0),
            which in 0usize..4,
        ) {
            let s = shapes()[which];
            let p = Vector3::from(p);
            let v = Vector3::from(v);
            let d = s.distance(&p);
            prop_assume!(d.core > 0.05);
            let h = 1e-5;
            let f = |x: &Vector3<f64>| s.distance(x).core;
            for i in 0..3 {
                let mut e = Vector3::zeros();
                e[i] = h;
                let fd = (f(&(p + e)) - f(&(p - e))) / (2.0 * h);
                prop_assert!((d.normal[i] - fd).abs() < 1e-6, "grad {} vs {}", d.normal[i], fd);
            }
            // d²/dt² D(p + t v) at t = 0 equals vᵀ H v, unless the path crosses a region
            // boundary within ±h (then skip).
            let same = |x: &Vector3<f64>| std::mem::discriminant(&s.distance(x).curvature) == std::mem::discriminant(&d.curvature);
            prop_assume!(same(&(p + v * h)) && same(&(p - v * h)));
            let fd2 = (f(&(p + v * h)) - 2.0 * d.core + f(&(p - v * h))) / (h * h);
            prop_assert!((d.curvature_term(&v) - fd2).abs() < 1e-3 * fd2.abs().max(1.0), "H {} vs {}", d.curvature_term(&v), fd2);
            if let Shape::Box { center, rotation, half_extents } = s {
                prop_assert!((d.core - box_distance_brute(&p, &center, &rotation, &half_extents)).abs() < 1e-12);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]
        /// The governor's scalar distance is the full one's surface distance, bit for bit,
        /// inside and outside every shape (the box also against the brute-force formula).
        #[test]
        fn surface_distance_is_the_full_distance(
            p in proptest::array::uniform3(-2.0f64..2.0),
            which in 0usize..4,
        ) {
            let s = shapes()[which];
            let p = Vector3::from(p);
            let fast = s.surface_distance(&p);
            prop_assert_eq!(fast.to_bits(), s.distance(&p).surface().to_bits());
            if let Shape::Box { center, rotation, half_extents } = s {
                prop_assert!((fast - box_distance_brute(&p, &center, &rotation, &half_extents)).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn inside_a_box_is_negative() {
        let s = Shape::Box {
            center: Vector3::zeros(),
            rotation: Matrix3::identity(),
            half_extents: Vector3::new(1.0, 1.0, 0.5),
        };
        let d = s.distance(&Vector3::new(0.2, 0.1, 0.4));
        assert!((d.core + 0.1).abs() < 1e-12);
        assert_eq!(d.normal, Vector3::new(0.0, 0.0, 1.0));
    }

    #[test]
    fn invalid_obstacles_are_detected() {
        let mut o = Obstacle::fixed(Shape::Sphere {
            center: Vector3::new(f64::NAN, 0.0, 0.0),
            radius: 0.1,
        });
        assert!(!o.is_valid());
        o.shape = Shape::Sphere {
            center: Vector3::zeros(),
            radius: -1.0,
        };
        assert!(!o.is_valid());
        o.shape = Shape::Plane {
            normal: Vector3::new(0.0, 0.0, 2.0),
            offset: 0.0,
        };
        assert!(!o.is_valid());
        o.shape = Shape::Plane {
            normal: Vector3::new(0.0, 0.0, 1.0),
            offset: 0.0,
        };
        assert!(o.is_valid());
    }
}
