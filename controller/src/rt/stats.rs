//! Loop statistics with fixed storage: histograms with 1 µs bins, so percentiles are exact
//! to a microsecond and recording never allocates.

/// A histogram of non-negative durations in whole microseconds, saturating at its top bin.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u32]>,
    count: u64,
    max_us: f64,
    sum_us: f64,
}

impl Histogram {
    /// A histogram covering 0..`range_us` µs (allocates once, here).
    pub fn new(range_us: usize) -> Self {
        Self {
            bins: vec![0; range_us.max(1)].into_boxed_slice(),
            count: 0,
            max_us: 0.0,
            sum_us: 0.0,
        }
    }

    /// Records one value (µs).
    #[inline]
    pub fn record(&mut self, us: f64) {
        let us = if us.is_finite() { us.max(0.0) } else { 0.0 };
        let i = (us as usize).min(self.bins.len() - 1);
        self.bins[i] = self.bins[i].saturating_add(1);
        self.count += 1;
        self.sum_us += us;
        if us > self.max_us {
            self.max_us = us;
        }
    }

    /// Number of values.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `p`-quantile (0..1), as the upper edge of its bin (µs); 0 when empty.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = ((p.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n as u64;
            if seen >= target {
                return ((i + 1) as f64).min(self.max_us.max(i as f64));
            }
        }
        self.max_us
    }

    /// Largest value (µs).
    pub fn max(&self) -> f64 {
        self.max_us
    }

    /// Mean (µs).
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_us / self.count as f64
        }
    }
}

/// Statistics of one loop run.
#[derive(Debug, Clone)]
pub struct LoopStats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that finished after the next deadline.
    pub overruns: u64,
    /// Wake-up lateness against the absolute deadline (µs).
    pub period_err: Histogram,
    /// Time from wake-up to command written (µs).
    pub step: Histogram,
    /// Inputs rejected (stale, out of order, non-finite, out of workspace).
    pub rejected_inputs: u64,
    /// Fabric step errors (each answered with a safe deceleration).
    pub step_errors: u64,
    /// Telemetry samples dropped because the consumer was behind.
    pub telemetry_dropped: u64,
    /// Ticks held because the subgoal's position lay inside a box obstacle (a table,
    /// a shelf): reaching it would push the robot through the box.
    pub goal_inside_obstacle_ticks: u64,
    /// Ticks held because perception was stale (`[input] obstacles_required`).
    pub perception_stale_ticks: u64,
    /// Obstacle sources dropped for age (`input.max_age_s`), checked every tick.
    pub stale_sources: u64,
    /// Obstacles left out of the fabric's set for capacity, summed over ticks.
    pub obstacles_dropped: u64,
    /// The most left out in one tick.
    pub obstacles_dropped_max: u32,
    /// Ticks whose command the drivers' limits scaled down.
    pub limited_ticks: u64,
    /// Subgoals ignored because the controller was paused (after a fault).
    pub paused_subgoals: u64,
}

impl LoopStats {
    /// Empty statistics.
    pub fn new() -> Self {
        Self {
            ticks: 0,
            overruns: 0,
            period_err: Histogram::new(200_000),
            step: Histogram::new(100_000),
            rejected_inputs: 0,
            step_errors: 0,
            telemetry_dropped: 0,
            goal_inside_obstacle_ticks: 0,
            perception_stale_ticks: 0,
            stale_sources: 0,
            obstacles_dropped: 0,
            obstacles_dropped_max: 0,
            limited_ticks: 0,
            paused_subgoals: 0,
        }
    }
}

impl Default for LoopStats {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_a_sorted_sample() {
        let mut h = Histogram::new(1000);
        let mut v: Vec<f64> = (0..997).map(|i| ((i * 37) % 500) as f64 + 0.5).collect();
        for x in &v {
            h.record(*x);
        }
        v.sort_by(f64::total_cmp);
        for p in [0.5, 0.9, 0.99] {
            let exact = v[((p * v.len() as f64).ceil() as usize) - 1];
            let q = h.quantile(p);
            assert!(q >= exact && q - exact <= 1.0, "p{p}: {q} vs {exact}");
        }
        assert_eq!(h.max(), 499.5);
        assert_eq!(h.count(), 997);
    }

    #[test]
    fn saturates_instead_of_panicking() {
        let mut h = Histogram::new(10);
        h.record(1e9);
        h.record(f64::NAN);
        h.record(-5.0);
        assert_eq!(h.count(), 3);
        assert_eq!(h.max(), 1e9);
    }
}
