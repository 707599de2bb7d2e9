//! The engine's short time-ordered histories and the interpolation of their values to a fix's
//! time.

use std::collections::VecDeque;

use mission::geometry;

/// The items just before and just after a time.
pub(super) type Bracket<'a, T> = (Option<&'a (f64, T)>, Option<&'a (f64, T)>);

/// A value at a time, in a short time-ordered history.
#[derive(Debug, Clone)]
pub(super) struct History<T> {
    items: VecDeque<(f64, T)>,
}

impl<T> Default for History<T> {
    fn default() -> Self {
        History {
            items: VecDeque::new(),
        }
    }
}

impl<T> History<T> {
    /// Adds in time order; an out-of-order item is inserted at its place.
    pub(super) fn push(&mut self, t: f64, value: T) {
        if self.items.back().is_none_or(|(last, _)| *last <= t) {
            self.items.push_back((t, value));
        } else {
            let at = self.items.partition_point(|(ti, _)| *ti <= t);
            self.items.insert(at, (t, value));
        }
    }

    /// The latest item at or before `t`, and the first after it.
    pub(super) fn bracket(&self, t: f64) -> Bracket<'_, T> {
        let at = self.items.partition_point(|(ti, _)| *ti <= t);
        let before = at.checked_sub(1).and_then(|i| self.items.get(i));
        (before, self.items.get(at))
    }

    /// The value latest in time.
    pub(super) fn latest(&self) -> Option<&T> {
        self.items.back().map(|(_, v)| v)
    }

    /// Drops items older than `t`, keeping the latest one at or before it.
    pub(super) fn prune_before(&mut self, t: f64) {
        while self.items.len() > 1 && self.items[1].0 <= t {
            self.items.pop_front();
        }
    }
}

/// Interpolates between two bracketing values, or holds one; `None` if too far.
pub(super) fn interpolate<T: Copy>(
    t: f64,
    (before, after): Bracket<'_, T>,
    max_gap: f64,
    hold: f64,
    lerp: impl Fn(T, T, f64) -> T,
) -> Option<T> {
    match (before, after) {
        (Some(&(t0, a)), Some(&(t1, b))) if t1 - t0 <= max_gap => {
            let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
            Some(lerp(a, b, s))
        }
        (Some(&(t0, a)), after) => {
            let held_after = after.filter(|&&(t1, _)| t1 - t <= hold && t1 - t < t - t0);
            match held_after {
                Some(&(_, b)) => Some(b),
                None => (t - t0 <= hold).then_some(a),
            }
        }
        (None, Some(&(t1, b))) => (t1 - t <= hold).then_some(b),
        (None, None) => None,
    }
}

pub(super) fn lerp_angle(a: f64, b: f64, s: f64) -> f64 {
    geometry::wrap_pi(a + s * geometry::wrap_pi(b - a))
}

pub(super) fn lerp_point(a: (f64, f64), b: (f64, f64), s: f64) -> (f64, f64) {
    (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_interpolates_across_the_seam() {
        let mut h = History::default();
        h.push(0.0, 3.0);
        h.push(1.0, -3.0);
        // 3.0 -> -3.0 the short way passes pi; halfway is pi (or -pi).
        let mid = interpolate(0.5, h.bracket(0.5), 3.0, 1.0, lerp_angle).unwrap();
        assert!((mid.abs() - std::f64::consts::PI).abs() < 1e-12, "{mid}");
    }
}
