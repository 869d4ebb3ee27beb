//! Fabric parameters: the leaf expressions' constants, the root's forcing and damping, and
//! the conventions that let the reference package (`fabrics` 0.10.0) be reproduced exactly.
//!
//! Two presets: [`FabricParams::reference`] is the reference package's defaults and
//! conventions, bit for bit in structure; [`FabricParams::default`] is our tuned controller
//! (plain metric distances, leaves with finite support, a stronger attractor). The deploy
//! config (`controller.toml`, `[fabrics]`) overrides any field.

use serde::Deserialize;

/// How a collision leaf measures distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistanceConvention {
    /// x = ‖d‖ / (r_body + r_obst) − 1 (the reference's `set_components` path).
    Normalized,
    /// x = ‖d‖ − r_body − r_obst, in metres (the reference's config-file path).
    Plain,
}

/// The root's forcing type (the reference's `forcing_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForcingType {
    /// q̈ = −h_F − (a_ex + β)(q̇ − M_F⁻¹ v_target): the reference default.
    SpeedControlled,
    /// q̈ = −h_G (no attractor).
    PureGeometry,
    /// q̈ = −h_G − α_ex q̇.
    ExecutionEnergy,
    /// q̈ = −h_F − α_G q̇.
    Forced,
    /// q̈ = −h_F − α_fex q̇.
    ForcedEnergized,
}

/// A barrier leaf: geometry h(x, ẋ) = −k_g · x^(−p_g) · w(x) · gate_g(ẋ) · ẋ² and energy
/// L(x, ẋ) = k_e · x^(−p_e) · w(x) · gate_e(ẋ) · ẋ², where gate(ẋ) = ½(1 − sign ẋ) is 1
/// while approaching and w(x) = (1 − x/x_max)² below `support` (1 when unbounded).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Barrier {
    /// k_g.
    pub geometry_gain: f64,
    /// p_g.
    pub geometry_power: i32,
    /// Whether the geometry acts only while approaching.
    pub geometry_gated: bool,
    /// k_e.
    pub energy_gain: f64,
    /// p_e.
    pub energy_power: i32,
    /// Whether the energy (metric) acts only while approaching.
    pub energy_gated: bool,
    /// x_max: the leaf contributes exactly nothing for x ≥ x_max (`inf` = everywhere).
    pub support: f64,
}

/// The attractor: potential ψ = w · gain · (‖x‖ + log(1 + exp(−2 s ‖x‖)) / s) with
/// gradient w · gain · tanh(s‖x‖) x/‖x‖, and energy L = ẋᵀ G(x) ẋ with
/// G = ((high − low) · exp(−(width ‖x‖)²) + low) I.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Attractor {
    /// Potential gain (reference 5.0), m/s² at saturation.
    pub gain: f64,
    /// Sharpness s (1/m) of the tanh near the goal (reference 10).
    pub sharpness: f64,
    /// Metric near the goal (reference 2.0).
    pub metric_high: f64,
    /// Metric far from the goal (reference 0.3).
    pub metric_low: f64,
    /// Width (1/m) of the metric's Gaussian (reference 0.75).
    pub metric_width: f64,
}

/// Speed-controlled damping β = ½(tanh(−a_b(‖x_goal‖ − r_s)) + 1)·β_close + β_distant
/// + max(0, α_G − a_ex), and η = ½(tanh(−η_gain ‖q̇‖² − η_offset) + 1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damper {
    /// a_b (1/m), reference 0.5.
    pub alpha_b: f64,
    /// r_s (m), reference 0.02.
    pub radius_shift: f64,
    /// β_close (1/s), reference 6.5.
    pub beta_close: f64,
    /// β_distant (1/s), reference 0.01.
    pub beta_distant: f64,
    /// η gain, reference 0.45 (= 0.9 · ½).
    pub eta_gain: f64,
    /// η offset, reference 0.5.
    pub eta_offset: f64,
}

/// All fabric parameters.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FabricParams {
    /// Base energy ½ · m_base · q̇ᵀq̇ (reference 0.2).
    pub base_inertia: f64,
    /// Obstacle leaves (sphere, box, capsule).
    pub collision: Barrier,
    /// Plane leaves (floor, walls).
    pub plane: Barrier,
    /// Self-collision leaves.
    pub self_collision: Barrier,
    /// Joint-limit leaves (both sides).
    pub limit: Barrier,
    /// End-effector position attractor.
    pub attractor: Attractor,
    /// Weight of the position attractor's potential.
    pub position_weight: f64,
    /// Weight of each orientation (axis) attractor's potential.
    pub orientation_weight: f64,
    /// Speed control.
    pub damper: Damper,
    /// Root forcing.
    pub forcing: ForcingType,
    /// Sign of J̇q̇ in geometry pullbacks: +1 textbook f_q = Jᵀ(f + M J̇q̇); −1 reproduces the
    /// reference (its DifferentialMap stores −J̇). Energies always use the true curvature.
    pub curvature_sign: f64,
    /// Collision distance convention.
    pub distance: DistanceConvention,
    /// Leaves are evaluated at max(x, x_floor) so a penetrating state never divides by ≤ 0
    /// (0 = off, the reference).
    pub x_floor: f64,
    /// The reference's post-processing: q̈ = 0 when ‖q̈‖ < 1e-6 or > 1e6.
    pub reference_cutoff: bool,
    /// ε in (M + εI)⁻¹ and in the energization denominators.
    pub eps: f64,
    /// How the commanded velocity integrates the speed-controlled root
    /// q̈ = a − c·(q̇ − v_t), c = α_ex + β: `false` is explicit Euler v = q̇ + dt·q̈ (the
    /// reference); `true` treats the damping implicitly, v = (q̇ + dt·(a + c·v_t))/(1 + dt·c)
    /// when c > 0, which stays stable however stiff the damping gets near a barrier (the
    /// explicit step overshoots and reverses once dt·c > 2).
    pub implicit_damping: bool,
}

impl FabricParams {
    /// The reference package's defaults and conventions (fabrics 0.10.0,
    /// `ParameterizedFabricPlanner`, `set_components`).
    pub fn reference() -> Self {
        let unbounded = f64::INFINITY;
        let obstacle = Barrier {
            geometry_gain: 0.5,
            geometry_power: 5,
            geometry_gated: true,
            energy_gain: 0.1,
            energy_power: 1,
            energy_gated: false,
            support: unbounded,
        };
        Self {
            base_inertia: 0.2,
            collision: obstacle,
            plane: obstacle,
            self_collision: Barrier {
                geometry_power: 1,
                ..obstacle
            },
            limit: Barrier {
                geometry_gain: 0.1,
                geometry_power: 1,
                geometry_gated: false,
                energy_gain: 0.1,
                energy_power: 1,
                energy_gated: true,
                support: unbounded,
            },
            attractor: Attractor {
                gain: 5.0,
                sharpness: 10.0,
                metric_high: 2.0,
                metric_low: 0.3,
                metric_width: 0.75,
            },
            position_weight: 1.0,
            orientation_weight: 1.0,
            damper: Damper {
                alpha_b: 0.5,
                radius_shift: 0.02,
                beta_close: 6.5,
                beta_distant: 0.01,
                eta_gain: 0.45,
                eta_offset: 0.5,
            },
            forcing: ForcingType::SpeedControlled,
            curvature_sign: -1.0,
            distance: DistanceConvention::Normalized,
            x_floor: 0.0,
            reference_cutoff: true,
            eps: 1e-6,
            implicit_damping: false,
        }
    }

    /// Checks every number: every bad field, each named (as in controller.toml's
    /// `[fabrics]`, the file being `<fabric parameters>`).
    pub fn validate(&self) -> Result<(), crate::config::ConfigErrors> {
        let mut all = crate::config::ConfigErrors::new();
        self.check(&mut all.file("<fabric parameters>"));
        all.into_result(())
    }

    /// Every out-of-range parameter, added to `e`, each naming its `fabrics.` key. The
    /// ranges are physical: gains beyond them would make one 5 ms substep meaningless.
    pub fn check(&self, e: &mut crate::config::FileErrors<'_>) {
        let mut range = |v: f64, lo: f64, lo_open: bool, hi: f64, name: &str| {
            e.range(v, (lo, lo_open, hi), &format!("fabrics.{name}"), "")
        };
        range(self.base_inertia, 0.0, true, 1e3, "base_inertia");
        for (b, n) in [
            (&self.collision, "collision"),
            (&self.plane, "plane"),
            (&self.self_collision, "self_collision"),
            (&self.limit, "limit"),
        ] {
            range(
                b.geometry_gain,
                0.0,
                false,
                1e3,
                &format!("{n}.geometry_gain"),
            );
            range(b.energy_gain, 0.0, false, 1e3, &format!("{n}.energy_gain"));
        }
        let a = &self.attractor;
        range(a.gain, 0.0, true, 1e3, "attractor.gain");
        range(a.sharpness, 0.0, true, 1e3, "attractor.sharpness");
        range(a.metric_high, 0.0, true, 1e2, "attractor.metric_high");
        range(a.metric_low, 0.0, true, 1e2, "attractor.metric_low");
        range(a.metric_width, 0.0, false, 1e3, "attractor.metric_width");
        range(self.position_weight, 0.0, false, 1e2, "position_weight");
        range(
            self.orientation_weight,
            0.0,
            false,
            1e2,
            "orientation_weight",
        );
        let d = &self.damper;
        range(d.alpha_b, 0.0, false, 1e3, "damper.alpha_b");
        range(d.beta_close, 0.0, false, 1e3, "damper.beta_close");
        range(d.beta_distant, 0.0, false, 1e3, "damper.beta_distant");
        range(d.eta_gain, 0.0, false, 1e3, "damper.eta_gain");
        range(d.radius_shift, -10.0, false, 10.0, "damper.radius_shift");
        range(d.eta_offset, -1e3, false, 1e3, "damper.eta_offset");
        range(self.x_floor, 0.0, false, 0.1, "x_floor");
        range(self.eps, 0.0, true, 1.0, "eps");
        for (b, n) in [
            (&self.collision, "collision"),
            (&self.plane, "plane"),
            (&self.self_collision, "self_collision"),
            (&self.limit, "limit"),
        ] {
            e.check(
                !(b.support.is_nan() || b.support <= 0.0),
                format!("fabrics.{n}.support"),
                format!("{} must be > 0 (inf for unbounded)", b.support),
            );
            e.check(
                (0..=8).contains(&b.geometry_power) && (0..=8).contains(&b.energy_power),
                format!("fabrics.{n}.geometry_power/energy_power"),
                "must be in 0..=8",
            );
        }
        e.check(
            self.curvature_sign == 1.0 || self.curvature_sign == -1.0,
            "fabrics.curvature_sign",
            "must be +1 or -1",
        );
    }
}

impl Default for FabricParams {
    /// Our tuned controller (see deploy/dinova/controller.toml `[fabrics]` and
    /// testkit/examples/tune.rs for the measurements behind each value): metric
    /// distances with finite support (far leaves cost nothing and do not bias paths), a
    /// barrier geometry 4× the reference's (gain 2 on 1/x², against 0.5 on 1/x⁵ of the
    /// normalized distance, which is either too soft far out or too late close in), an
    /// attractor 4× the reference's, and near-critical damping at the goal (β_close 30/s
    /// against a near-goal stiffness of gain·sharpness = 200/s²) so goals are reached
    /// without overshoot.
    fn default() -> Self {
        let r = Self::reference();
        let collision = Barrier {
            geometry_gain: 2.0,
            geometry_power: 2,
            geometry_gated: true,
            energy_gain: 0.5,
            energy_power: 1,
            energy_gated: false,
            support: 0.25,
        };
        Self {
            base_inertia: 0.2,
            collision,
            plane: collision,
            self_collision: Barrier {
                support: 0.15,
                ..collision
            },
            limit: Barrier {
                geometry_gain: 0.1,
                geometry_power: 1,
                geometry_gated: true,
                energy_gain: 0.1,
                energy_power: 1,
                energy_gated: true,
                support: 0.5,
            },
            attractor: Attractor {
                gain: 20.0,
                sharpness: 10.0,
                metric_high: 2.0,
                metric_low: 0.3,
                metric_width: 0.75,
            },
            position_weight: 1.0,
            orientation_weight: 1.0,
            damper: Damper {
                beta_close: 30.0,
                beta_distant: 1.0,
                alpha_b: 4.0,
                radius_shift: 0.05,
                ..r.damper
            },
            forcing: ForcingType::SpeedControlled,
            curvature_sign: 1.0,
            distance: DistanceConvention::Plain,
            x_floor: 1e-3,
            reference_cutoff: false,
            eps: 1e-6,
            implicit_damping: true,
        }
    }
}
