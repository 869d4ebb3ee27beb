//! The coarse sphere set a robot publishes for its peers (`collision_spheres`): per link, the
//! bounding sphere of its model collision spheres, a link whose bounding sphere is larger than
//! [`SPLIT_RADIUS_M`] split in two along its longest axis. Every model sphere lies inside one
//! proxy, so a peer that keeps clear of the proxies keeps clear of the robot.
//!
//! One peer model for every reader: the controllers' fabrics and the planners see the same
//! published set (the simulator publishes it through the same function), 12–16 spheres for
//! the dinova instead of its 31 model spheres, so three peers fit the loop's obstacle
//! capacity beside perception.

use crate::kinematics::Data;
use crate::model::Model;
use nalgebra::Vector3;

/// A bounding sphere larger than this (m) is split in two.
pub const SPLIT_RADIUS_M: f64 = 0.25;

/// One proxy sphere, fixed in a link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proxy {
    /// Frame index.
    pub frame: usize,
    /// Centre in the frame (m).
    pub center: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
}

/// A proxy in the world: centre, radius and the centre's velocity (m, m, m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldProxy {
    /// Centre (world, m).
    pub center: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// Velocity of the centre (world, m/s).
    pub velocity: Vector3<f64>,
}

fn bound<const N: usize>(model: &Model<N>, idx: &[usize]) -> Proxy {
    let sp = model.spheres();
    let c = idx.iter().map(|&i| sp[i].center).sum::<Vector3<f64>>() / idx.len() as f64;
    let r = idx
        .iter()
        .map(|&i| (sp[i].center - c).norm() + sp[i].radius)
        .fold(0.0, f64::max);
    Proxy {
        frame: sp[idx[0]].frame,
        center: c,
        radius: r,
    }
}

/// The proxy set of a model (built once; allocates).
pub fn proxy_spheres<const N: usize>(model: &Model<N>) -> Vec<Proxy> {
    let sp = model.spheres();
    let mut frames: Vec<usize> = sp.iter().map(|s| s.frame).collect();
    frames.sort_unstable();
    frames.dedup();
    let mut out = Vec::new();
    for f in frames {
        let idx: Vec<usize> = (0..sp.len()).filter(|&i| sp[i].frame == f).collect();
        let b = bound(model, &idx);
        if b.radius <= SPLIT_RADIUS_M || idx.len() < 2 {
            out.push(b);
            continue;
        }
        let spread = |k: usize| {
            let v = idx.iter().map(|&i| sp[i].center[k]);
            v.clone().fold(f64::MIN, f64::max) - v.fold(f64::MAX, f64::min)
        };
        let k = (0..3)
            .max_by(|&a, &b| spread(a).total_cmp(&spread(b)))
            .unwrap_or(0);
        let (lo, hi): (Vec<usize>, Vec<usize>) =
            idx.iter().partition(|&&i| sp[i].center[k] < b.center[k]);
        for part in [lo, hi] {
            if !part.is_empty() {
                out.push(bound(model, &part));
            }
        }
    }
    out
}

/// The proxies in the world at the state `kin` was last computed for (positions and
/// velocities: [`crate::kinematics::forward`] with q and q̇).
pub fn world_proxies<'a, const N: usize>(
    proxies: &'a [Proxy],
    kin: &'a Data<N>,
) -> impl Iterator<Item = WorldProxy> + 'a {
    proxies.iter().map(move |p| {
        let f = kin.frame(p.frame);
        let r = f.rotation * p.center;
        WorldProxy {
            center: f.position + r,
            radius: p.radius,
            velocity: f.velocity + f.omega.cross(&r),
        }
    })
}
