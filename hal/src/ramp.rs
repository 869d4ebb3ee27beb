//! The drives' velocity ramp: how every driver here moves its reference velocity toward a
//! command (at a constant rate, holding the command once reached). One definition for the
//! drivers that produce the ramp (the Kinova trajectories) and for the controller's braking
//! governor that predicts it.

/// Distance along a velocity ramp: from `v0` toward `target` at rate `a` for `t` seconds
/// (holding `target` once reached). Returns (distance, final velocity).
#[inline]
pub fn ramp(v0: f64, target: f64, a: f64, t: f64) -> (f64, f64) {
    if t <= 0.0 {
        return (0.0, v0);
    }
    let gap = target - v0;
    let t_reach = if a > 0.0 {
        gap.abs() / a
    } else {
        f64::INFINITY
    };
    if t <= t_reach {
        let v1 = v0 + gap.signum() * a * t;
        ((v0 + v1) * 0.5 * t, v1)
    } else {
        (
            (v0 + target) * 0.5 * t_reach + target * (t - t_reach),
            target,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::ramp;

    #[test]
    fn ramp_reaches_and_holds() {
        // 0 → 1 at 2 /s² reaches after 0.5 s (0.25 covered), then 0.5 s at 1.
        let (d, v) = ramp(0.0, 1.0, 2.0, 1.0);
        assert!((d - 0.75).abs() < 1e-12 && v == 1.0);
        // Braking from 1 at 0.5 /s²: 1 m after 2 s.
        let (d, v) = ramp(1.0, 0.0, 0.5, 5.0);
        assert!((d - 1.0).abs() < 1e-12 && v == 0.0);
        // Not there yet.
        let (d, v) = ramp(1.0, -1.0, 1.0, 0.5);
        assert!((v - 0.5).abs() < 1e-12 && (d - 0.375).abs() < 1e-12);
    }

    /// Against a fine explicit integration of the same ramp.
    #[test]
    fn ramp_is_the_integral_of_its_velocity() {
        for &(v0, target, a, t) in &[
            (0.3f64, -0.2f64, 0.86f64, 0.9f64),
            (-0.1, 0.4, 8.6, 0.04),
            (0.0, 0.0, 1.0, 1.0),
            (0.5, 0.5, 2.0, 0.3),
        ] {
            let n = 200_000;
            let h = t / n as f64;
            let (mut v, mut d) = (v0, 0.0);
            for _ in 0..n {
                let nv = v + (target - v).clamp(-a * h, a * h);
                d += 0.5 * (v + nv) * h;
                v = nv;
            }
            let (dd, vv) = ramp(v0, target, a, t);
            assert!(
                (dd - d).abs() < 1e-6 && (vv - v).abs() < 1e-9,
                "{v0} {target} {a} {t}"
            );
        }
    }
}
