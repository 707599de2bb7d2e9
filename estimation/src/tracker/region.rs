//! The regions of the cloud a controller or a standoff reads: weighted draws of the cloud or of
//! its core (the credible ellipse of a given mass) for the target set, and the radius about
//! the estimate holding a given mass.

use super::{advanced, Particle, Tracker};

impl Tracker {
    /// `count` positions drawn systematically by weight from the cloud dead-reckoned to `t`
    /// (deterministic: the k-th is the particle where the cumulative weight passes (k + 1/2) /
    /// count), for the controller's target set. Empty while waiting.
    pub fn downsample(&self, t: f64, count: usize) -> Vec<[f64; 2]> {
        self.downsample_within(t, count, 1.0)
    }

    /// [`Tracker::downsample`] of the cloud's core: the particles nearest the weighted mean in
    /// the covariance's metric that together hold `mass` (in (0, 1]) of the weight, i.e. the
    /// credible ellipse of that mass. `mass` = 1 is the whole cloud (the same points as
    /// [`Tracker::downsample`]); a smaller one drops the tails, which the closest-target rule
    /// would otherwise keep the vehicles a circle radius away from.
    pub fn downsample_within(&self, t: f64, count: usize, mass: f64) -> Vec<[f64; 2]> {
        let s = self.current();
        if s.particles.is_empty() || count == 0 {
            return Vec::new();
        }
        let dt = t - s.t;
        let moved: Vec<Particle> = advanced(s, dt).collect();
        let core = if mass < 1.0 {
            self.core(t, &moved, mass)
        } else {
            (0..moved.len()).collect()
        };
        // the whole cloud's weights are normalised: 1 keeps the bits of the plain draw
        let total: f64 = if mass < 1.0 {
            core.iter().map(|&i| moved[i].weight).sum()
        } else {
            1.0
        };
        let mut out = Vec::with_capacity(count);
        let mut cumulative = 0.0;
        let mut k_in = 0;
        for k in 0..count {
            let u = (k as f64 + 0.5) / count as f64 * total;
            while k_in + 1 < core.len() && cumulative + moved[core[k_in]].weight < u {
                cumulative += moved[core[k_in]].weight;
                k_in += 1;
            }
            let p = &moved[core[k_in]];
            out.push([p.x, p.y]);
        }
        out
    }

    /// Indices (ascending) of the particles of `moved` (the cloud at `t`) nearest the mean in
    /// the Mahalanobis metric that hold at least `mass` of the weight (Euclidean when the
    /// covariance is singular).
    fn core(&self, t: f64, moved: &[Particle], mass: f64) -> Vec<usize> {
        let Some(e) = self.estimate_at(t) else {
            return Vec::new();
        };
        let [[a, b], [_, d]] = e.covariance;
        let det = a * d - b * b;
        let (ia, ib, id) = if det > 0.0 && det.is_finite() {
            (d / det, -b / det, a / det)
        } else {
            (1.0, 0.0, 1.0)
        };
        let mut order: Vec<(f64, usize)> = moved
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (x, y) = (p.x - e.mean[0], p.y - e.mean[1]);
                (ia * x * x + 2.0 * ib * x * y + id * y * y, i)
            })
            .collect();
        order.sort_by(|l, r| l.0.total_cmp(&r.0).then(l.1.cmp(&r.1)));
        let mut kept = Vec::new();
        let mut held = 0.0;
        for (_, i) in order {
            if held >= mass {
                break;
            }
            held += moved[i].weight;
            kept.push(i);
        }
        kept.sort_unstable();
        kept
    }

    /// The radius (m) about the weighted mean of the cloud dead-reckoned to `t` within which
    /// `mass` (in (0, 1]) of the weight lies: the smallest distance whose disc about the mean
    /// holds at least that much. `None` while waiting.
    pub fn credible_radius(&self, t: f64, mass: f64) -> Option<f64> {
        let e = self.estimate_at(t)?;
        let s = self.current();
        let mut by_distance: Vec<(f64, f64)> = advanced(s, t - s.t)
            .map(|p| ((p.x - e.mean[0]).hypot(p.y - e.mean[1]), p.weight))
            .collect();
        by_distance.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut held = 0.0;
        for &(d, w) in &by_distance {
            held += w;
            if held >= mass {
                return Some(d);
            }
        }
        by_distance.last().map(|&(d, _)| d)
    }
}
