//! Stage 4 of the fabric step ([`super::step`]): the self-collision leaves.

use super::step::Geometry;
use super::{full_mask, leaf, DistanceConvention, FabricData, FabricParams, LeafId, StepReport};
use crate::model::{Model, MAX_SELF_PAIRS};

/// The self-collision leaves, rank-1 updates along (J_a − J_b)ᵀ g. Joints moving
/// both spheres rigidly contribute exactly nothing to a distance's Jacobian (prismatic:
/// equal columns; revolute: z × (p_a − p_b) ⊥ g), so only the joints that move one sphere
/// of the pair but not the other are touched.
///
/// A first pass culls on the squared distance (no square roots, no dependency between
/// pairs); culled pairs have clearance ≥ the cull floor, so they only matter for the
/// reported minimum when nothing nearer was seen (the last pass).
pub(super) fn self_collision_leaves<const N: usize>(
    p: &FabricParams,
    model: &Model<N>,
    data: &mut FabricData<N>,
    geo: &mut Geometry<N>,
    report: &mut StepReport,
) {
    let b = &p.self_collision;
    let spheres = model.spheres();
    let pairs = model.self_pairs();
    let mut live = [0u16; MAX_SELF_PAIRS];
    let mut n_live = 0;
    let mut culled = false;
    for (k, &(ia, ib)) in pairs.iter().enumerate().take(MAX_SELF_PAIRS) {
        let (ia, ib) = (ia as usize, ib as usize);
        let dvec = data.ws[ia].p - data.ws[ib].p;
        let rr = spheres[ia].radius + spheres[ib].radius;
        let reach = match p.distance {
            DistanceConvention::Plain => rr + b.support,
            DistanceConvention::Normalized => rr * (1.0 + b.support),
        };
        if dvec.norm_squared() >= reach * reach {
            culled = true;
        } else {
            live[n_live] = k as u16;
            n_live += 1;
        }
    }
    let cull_floor = match p.distance {
        DistanceConvention::Plain => b.support,
        DistanceConvention::Normalized => 0.0,
    };
    for &k in &live[..n_live] {
        if self_pair_leaf(p, model, data, usize::from(k), geo, report) {
            report.active_leaves += 1;
            report.active_self_pairs += 1;
        }
    }
    if culled && report.min_clearance > cull_floor {
        for (k, &(ia, ib)) in pairs.iter().enumerate() {
            let (ia, ib) = (ia as usize, ib as usize);
            let c =
                (data.ws[ia].p - data.ws[ib].p).norm() - spheres[ia].radius - spheres[ib].radius;
            report.note(c, LeafId::SelfPair(k as u16));
        }
    }
}

/// Self-collision pair `k` (in reach): its leaf added to `geo`; whether it contributed.
fn self_pair_leaf<const N: usize>(
    p: &FabricParams,
    model: &Model<N>,
    data: &mut FabricData<N>,
    k: usize,
    geo: &mut Geometry<N>,
    report: &mut StepReport,
) -> bool {
    let b = &p.self_collision;
    let spheres = model.spheres();
    let pair = model.self_pairs()[k];
    let (ia, ib) = (pair.0 as usize, pair.1 as usize);
    let (sa, sb) = (&spheres[ia], &spheres[ib]);
    let dvec = data.ws[ia].p - data.ws[ib].p;
    let rr = sa.radius + sb.radius;
    let dist = dvec.norm();
    let clearance = dist - rr;
    report.note(clearance, LeafId::SelfPair(k as u16));
    let (x, inv_scale) = match p.distance {
        DistanceConvention::Normalized => {
            let inv = 1.0 / rr;
            (dist * inv - 1.0, inv)
        }
        DistanceConvention::Plain => (clearance, 1.0),
    };
    if x >= b.support || dist == 0.0 {
        return false;
    }
    let inv_dist = 1.0 / dist;
    let n = dvec * inv_dist;
    let g = n * inv_scale;
    let dd = data.ws[ia].pd - data.ws[ib].pd;
    let xd = g.dot(&dd);
    let n_dd = n.dot(&dd);
    let curv = (n.dot(&(data.ws[ia].jdqd - data.ws[ib].jdqd))
        + (dd.norm_squared() - n_dd * n_dd) * inv_dist)
        * inv_scale;
    let e = leaf::barrier(b, x.max(p.x_floor), xd);
    if e.m == 0.0 && e.f == 0.0 && e.fe == 0.0 {
        return false;
    }
    let (ma, mb) = (data.ws[ia].mask, data.ws[ib].mask);
    let (only_a, only_b) = (ma & !mb, mb & !ma);
    if only_a != 0 {
        data.ws[ia].ensure_j(model, &data.kin, sa);
    }
    if only_b != 0 {
        data.ws[ib].ensure_j(model, &data.kin, sb);
    }
    // The row's non-zero entries, in ascending joint order.
    let mut idx = [0usize; N];
    let mut val = [0.0f64; N];
    let mut cnt = 0;
    let mut bits = (only_a | only_b) & full_mask::<N>();
    while bits != 0 {
        let c = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        let v = if only_a & (1 << c) != 0 {
            g.dot(&data.ws[ia].pk.j.column(c))
        } else {
            -g.dot(&data.ws[ib].pk.j.column(c))
        };
        idx[cnt] = c;
        val[cnt] = v;
        cnt += 1;
    }
    let sigma = p.curvature_sign;
    let (cf, cfe) = (e.f + sigma * e.m * curv, e.fe + e.m * curv);
    let mm: &mut [[f64; N]; N] = &mut geo.m.data.0;
    for i in 0..cnt {
        let (ri, vi) = (idx[i], val[i]);
        let mi = e.m * vi;
        for jx in i..cnt {
            mm[idx[jx]][ri] += mi * val[jx];
        }
        geo.f[ri] += vi * cf;
        geo.fe[ri] += vi * cfe;
    }
    true
}
