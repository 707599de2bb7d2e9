//! The animal's motion regimes (the multiple-model motion, [`super::RegimesConfig`]): which
//! regime a particle is in, the Markov chain that switches it over a gap between detections, and
//! the switch of one run of particles (a regime and a turn rate each) by one generator word
//! a particle.

use serde::{Deserialize, Serialize};

use super::noise::noise2_of;
use super::RegimesConfig;

/// Number of regimes.
pub const REGIMES: usize = 4;

/// A particle's motion regime. In the cloud's arrays it is stored as its index (a float, like
/// every other state), in this order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// Under about 0.05 m/s.
    Resting,
    /// About 0.1-0.7 m/s; every particle of the random-walk model is in it.
    #[default]
    Cruising,
    /// Transits and bursts, 0.8-1.5 m/s.
    Fast,
    /// A steady turn at the particle's own turn rate.
    Turning,
}

impl Regime {
    pub const ALL: [Regime; REGIMES] = [
        Regime::Resting,
        Regime::Cruising,
        Regime::Fast,
        Regime::Turning,
    ];

    /// Its index (its place in [`Regime::ALL`] and in the switching matrix).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The regime of a stored index (rounded; out of range: the nearest end).
    pub fn from_stored(v: f64) -> Regime {
        Regime::ALL[(v.max(0.0) as usize).min(REGIMES - 1)]
    }
}

/// The index [`Regime::Turning`] is stored as.
const TURNING: f64 = 3.0;

type Matrix = [[f64; REGIMES]; REGIMES];

fn product(a: &Matrix, b: &Matrix) -> Matrix {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..REGIMES).map(|k| a[i][k] * b[k][j]).sum()))
}

/// `m` to the power `k`, by squaring.
fn power(m: &Matrix, k: usize) -> Matrix {
    let mut out: Matrix = std::array::from_fn(|i| std::array::from_fn(|j| f64::from(i == j)));
    let (mut base, mut k) = (*m, k);
    while k > 0 {
        if k & 1 == 1 {
            out = product(&out, &base);
        }
        base = product(&base, &base);
        k >>= 1;
    }
    out
}

/// The chain over a substep of `h` s (at most 1): I + h (P - I), P the one-second matrix.
fn substep_matrix(p: &Matrix, h: f64) -> Matrix {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let identity = if i == j { 1.0 } else { 0.0 };
            identity + h * (p[i][j] - identity)
        })
    })
}

/// The long-run share of each regime (each row of P^(2^24), by squaring): the initial draw.
pub(crate) fn stationary(p: &Matrix) -> [f64; REGIMES] {
    let mut m = *p;
    for _ in 0..24 {
        m = product(&m, &m);
    }
    let row = m[0];
    let sum: f64 = row.iter().sum();
    row.map(|v| v / sum)
}

/// Cumulative thresholds of each row of a stochastic matrix (the last entry, 1, left out): the
/// regime a uniform u picks from row i is the number of thresholds at or below u.
fn thresholds(m: &Matrix) -> [[f64; REGIMES - 1]; REGIMES] {
    m.map(|row| {
        let mut sum = 0.0;
        std::array::from_fn(|j| {
            sum += row[j];
            sum
        })
    })
}

/// `a[r]` for a stored regime index `r` (0, 1, 2 or 3) by selects, no gather nor bounds check,
/// so that a loop of it vectorises.
#[inline(always)]
pub(crate) fn select(a: &[f64; REGIMES], r: f64) -> f64 {
    let low = if r < 0.5 { a[0] } else { a[1] };
    let high = if r < 2.5 { a[2] } else { a[3] };
    if r < 1.5 {
        low
    } else {
        high
    }
}

/// A uniform in [0, 1) from the low 32 bits of `bits` (the rest must be 0): as the top of the
/// mantissa of a float in [1, 2), without a conversion (which AVX2 has not for 64-bit integers).
#[inline(always)]
fn unit(bits: u64) -> f64 {
    f64::from_bits(0x3ff0_0000_0000_0000 | (bits << 20)) - 1.0
}

/// The switch of every particle over one gap: the chain's thresholds for the gap and the turn
/// rate's walk.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Switching {
    /// `thresholds[k][i]`: the k-th cumulative threshold of row i (by column, for [`select`]).
    thresholds: [[f64; REGIMES]; REGIMES - 1],
    /// Sigma of a turning particle's turn-rate step over the gap (rad/s).
    turn_step: f64,
    max_turn: f64,
}

impl Switching {
    /// The chain over `steps` substeps of `h` s (a gap of `steps` * `h`), the turn rate's walk
    /// over it times `inflation`.
    pub fn new(c: &RegimesConfig, steps: usize, h: f64, inflation: f64) -> Switching {
        let m = power(&substep_matrix(&c.switching, h.min(1.0)), steps);
        let rows = thresholds(&m);
        Switching {
            thresholds: std::array::from_fn(|k| rows.map(|row| row[k])),
            turn_step: c.turn_rate_sigma * (steps as f64 * h).sqrt() * inflation,
            max_turn: c.max_turn_rate,
        }
    }

    /// Particle `j`'s regime and turn rate after the gap, from those before (`from`, `turn`)
    /// and its word `w`: the high 32 bits pick the regime, the low ones draw the turn rate. A
    /// particle that stays turning steps its rate (a bell-shaped step of `turn_step`); one that
    /// starts turning draws a rate uniform in +-`max_turn`; the others have none. Rates are
    /// clamped to +-`max_turn`. Selects, no branch, so that a loop of it vectorises (copy the
    /// switch into a local first: then the loop reads no memory its outputs might alias).
    #[inline(always)]
    pub fn switched(&self, w: u64, from: f64, turn: f64) -> (f64, f64) {
        let u = unit(w >> 32);
        let mut to = 0.0;
        for column in &self.thresholds {
            to += if u >= select(column, from) { 1.0 } else { 0.0 };
        }
        let (step, _) = noise2_of(w);
        let fresh = (unit(w & 0xffff_ffff) * 2.0 - 1.0) * self.max_turn;
        let rate = if from == TURNING {
            turn + self.turn_step * step
        } else {
            fresh
        };
        let rate = rate.max(-self.max_turn).min(self.max_turn);
        (to, if to == TURNING { rate } else { 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_chain_keeps_every_regime_and_its_gap_matrix_is_the_power() {
        let c = RegimesConfig::default();
        let pi = stationary(&c.switching);
        // each regime holds a share of the cloud, so a switch of the animal finds particles:
        // resting 0.196, cruising 0.506, fast 0.103, turning 0.195
        for (r, share) in Regime::ALL.iter().zip(pi) {
            assert!(share > 0.1 && share < 0.55, "{r:?}: {share}");
        }
        // stationary: pi P = pi
        let next: Vec<f64> = (0..REGIMES)
            .map(|j| (0..REGIMES).map(|i| pi[i] * c.switching[i][j]).sum())
            .collect();
        for j in 0..REGIMES {
            assert!((next[j] - pi[j]).abs() < 1e-12, "{next:?} vs {pi:?}");
        }
        // one-second substeps: P^10 over 10 s; a row's thresholds rise to 1
        let s = Switching::new(&c, 10, 1.0, 1.0);
        let mut p10 = c.switching;
        for _ in 1..10 {
            p10 = product(&p10, &c.switching);
        }
        for (i, cumulative) in thresholds(&p10).iter().enumerate() {
            for (k, expected) in cumulative.iter().enumerate() {
                let got = s.thresholds[k][i];
                assert!((got - expected).abs() < 1e-12, "{got} vs {expected}");
            }
            assert!(cumulative[REGIMES - 2] < 1.0);
        }
    }

    #[test]
    fn select_picks_the_entry_and_unit_is_uniform_on_32_bits() {
        let a = [10.0, 11.0, 12.0, 13.0];
        for r in Regime::ALL {
            assert_eq!(select(&a, r.index() as f64), a[r.index()]);
        }
        assert_eq!(unit(0), 0.0);
        assert_eq!(unit(0xffff_ffff), 1.0 - 2f64.powi(-32));
        assert_eq!(unit(1 << 31), 0.5);
    }

    #[test]
    fn the_switch_follows_the_chain_and_bounds_the_turn_rate() {
        let c = RegimesConfig::default();
        let s = Switching::new(&c, 30, 1.0, 1.0);
        let n = 200_000;
        let mut rng = super::super::stream::TrackerRng::seed_from_u64(5);
        let mut words = vec![0; n];
        rng.fill(&mut words);
        // every particle turning at the largest rate
        let (to_regime, to_turn): (Vec<f64>, Vec<f64>) = words
            .iter()
            .map(|&w| s.switched(w, TURNING, c.max_turn_rate))
            .unzip();
        let mut p30 = c.switching;
        for _ in 1..30 {
            p30 = product(&p30, &c.switching);
        }
        for (j, expected) in p30[Regime::Turning.index()].iter().enumerate() {
            let share = to_regime.iter().filter(|&&r| r == j as f64).count() as f64 / n as f64;
            assert!(
                (share - expected).abs() < 0.005,
                "to {j}: {share} vs {expected}"
            );
        }
        for (&r, &w) in to_regime.iter().zip(&to_turn) {
            assert!(w.abs() <= c.max_turn_rate, "{w}");
            if r != TURNING {
                assert_eq!(w, 0.0);
            }
        }
        // those that stayed turning stepped their rate (clamped at the top, so below on average)
        let stayed: Vec<f64> = to_regime
            .iter()
            .zip(&to_turn)
            .filter(|(&r, _)| r == TURNING)
            .map(|(_, &w)| w)
            .collect();
        let mean = stayed.iter().sum::<f64>() / stayed.len() as f64;
        assert!(
            mean < c.max_turn_rate && mean > 0.8 * c.max_turn_rate,
            "{mean}"
        );
    }
}
