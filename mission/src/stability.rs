//! Stability of the control laws: the exact (Jury) condition of the (rho, beta) loop (eq. 17)
//! over all of [v_min, v_max], the paper's eq. 21 real-eigenvalue bound as a warning, and the
//! phase-chain (eq. 23) eigenvalue condition for the actual number of vehicles.

// Bounds are written `!(x > bound)` on purpose: a NaN must break every bound.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::control::Gains;
use message_text::Num;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A configuration the controller cannot run stably; each names the bound and its numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StabilityError {
    #[error(
        "dt = {} must be a positive, finite control period",
        Num(*.dt)
    )]
    Period { dt: f64 },
    #[error(
        "speed limits v_min = {}, v_max = {} must satisfy 0 < v_min <= v_max",
        Num(*.v_min), Num(*.v_max)
    )]
    SpeedLimits { v_min: f64, v_max: f64 },
    #[error(
        "K_rho = {} breaks the (rho, beta) bound a = K_rho v dt > 0 (eq. 19): \
         a = {} at v = {}",
        Num(*.k_rho), Num(*.a), Num(*.v)
    )]
    LoopPositive { k_rho: f64, v: f64, a: f64 },
    #[error(
        "K_beta = {}, K_rho = {} break the (rho, beta) bound a = K_rho v dt < K_beta: \
         a = {} at v = {} (eq. 17 determinant >= 1)",
        Num(*.k_beta), Num(*.k_rho), Num(*.a), Num(*.v)
    )]
    LoopBelowKBeta {
        k_rho: f64,
        k_beta: f64,
        v: f64,
        a: f64,
    },
    #[error(
        "K_beta = {}, K_rho = {} break the (rho, beta) bound a = K_rho v dt > K_beta - 2 = {}: \
         a = {} at v = {} (eq. 17 determinant <= -1)",
        Num(*.k_beta), Num(*.k_rho), Num(*.bound), Num(*.a), Num(*.v)
    )]
    LoopAboveKBetaMinus2 {
        k_rho: f64,
        k_beta: f64,
        v: f64,
        a: f64,
        bound: f64,
    },
    #[error(
        "K_beta = {}, K_rho = {} break the (rho, beta) bound a = K_rho v dt > 2 K_beta - 4 = {}: \
         a = {} at v = {} (eq. 17 eigenvalue <= -1)",
        Num(*.k_beta), Num(*.k_rho), Num(*.bound), Num(*.a), Num(*.v)
    )]
    LoopAbove2KBetaMinus4 {
        k_rho: f64,
        k_beta: f64,
        v: f64,
        a: f64,
        bound: f64,
    },
    #[error(
        "K_gamma = {} breaks the phase-chain bound for n = {n}: eigenvalue {} \
         (k = {k}) outside (-1, 1)",
        Num(*.k_gamma), Num(*.eigenvalue)
    )]
    PhaseChain {
        k_gamma: f64,
        n: usize,
        k: usize,
        eigenvalue: f64,
    },
}

/// A stable configuration the paper's stricter bounds would not accept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StabilityWarning {
    /// v_max > K_beta^2 / (4 K_rho dt): complex eigenvalues, the (rho, beta) loop oscillates.
    Eq21RealEigenvalues { v_max: f64, bound: f64 },
}

impl std::fmt::Display for StabilityWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StabilityWarning::Eq21RealEigenvalues { v_max, bound } => write!(
                f,
                "eq. 21: v_max = {} exceeds K_beta^2 / (4 K_rho dt) = {}: complex \
                 eigenvalues above v = {}, the (rho, beta) loop is stable but oscillates",
                Num(*v_max),
                Num(*bound),
                Num(*bound)
            ),
        }
    }
}

/// The margins `circum check` prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopReport {
    /// a = K_rho v dt at v_min and v_max.
    pub a_min: f64,
    pub a_max: f64,
    /// The largest eigenvalue magnitude of eq. 17 over [v_min, v_max] (sampled, ends included).
    pub spectral_radius: f64,
    pub warnings: Vec<StabilityWarning>,
}

/// The phase chain's margins for one cluster size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainReport {
    pub n: usize,
    /// max |lambda_k| over k = 1..n-1 (0 for n = 1: no phase errors).
    pub spectral_radius: f64,
}

/// The eigenvalues of the eq. 17 matrix [[1, v dt], [-K_rho, 1 - K_beta]] as (re, im) pairs.
pub fn loop_eigenvalues(k_rho: f64, k_beta: f64, v: f64, dt: f64) -> [(f64, f64); 2] {
    let a = k_rho * v * dt;
    let trace = 2.0 - k_beta;
    let disc = k_beta * k_beta - 4.0 * a; // trace^2 - 4 det
    if disc >= 0.0 {
        let s = disc.sqrt();
        [((trace + s) / 2.0, 0.0), ((trace - s) / 2.0, 0.0)]
    } else {
        let s = (-disc).sqrt();
        [(trace / 2.0, s / 2.0), (trace / 2.0, -s / 2.0)]
    }
}

/// The largest eigenvalue magnitude of eq. 17 at speed v.
pub fn loop_spectral_radius(k_rho: f64, k_beta: f64, v: f64, dt: f64) -> f64 {
    loop_eigenvalues(k_rho, k_beta, v, dt)
        .iter()
        .map(|(re, im)| re.hypot(*im))
        .fold(0.0, f64::max)
}

/// The exact (Jury) condition at one a = K_rho v dt: 0 < a < K_beta, a > K_beta - 2,
/// a > 2 K_beta - 4 (trace 2 - K_beta, determinant 1 - K_beta + a).
pub fn loop_stable_at(k_rho: f64, k_beta: f64, v: f64, dt: f64) -> bool {
    let a = k_rho * v * dt;
    a > 0.0 && a < k_beta && a > k_beta - 2.0 && a > 2.0 * k_beta - 4.0
}

/// The (rho, beta) loop over all v in [v_min, v_max]. The conditions are linear in v, so the
/// ends of the interval decide them. Err names the first bound broken; Ok carries the margins
/// and the eq. 21 warning.
pub fn check_loop(g: &Gains) -> Result<LoopReport, StabilityError> {
    if !(g.dt > 0.0 && g.dt.is_finite()) {
        return Err(StabilityError::Period { dt: g.dt });
    }
    if !(g.v_min > 0.0 && g.v_min <= g.v_max && g.v_max.is_finite()) {
        return Err(StabilityError::SpeedLimits {
            v_min: g.v_min,
            v_max: g.v_max,
        });
    }
    let (k_rho, k_beta) = (g.k_rho, g.k_beta);
    let a_at = |v: f64| k_rho * v * g.dt;
    // The smallest and largest a over the interval, and where they are (K_rho may be <= 0).
    let (v_lo, v_hi) = if k_rho >= 0.0 {
        (g.v_min, g.v_max)
    } else {
        (g.v_max, g.v_min)
    };
    let (a_lo, a_hi) = (a_at(v_lo), a_at(v_hi));
    if !(a_lo > 0.0) {
        return Err(StabilityError::LoopPositive {
            k_rho,
            v: v_lo,
            a: a_lo,
        });
    }
    if !(a_hi < k_beta) {
        return Err(StabilityError::LoopBelowKBeta {
            k_rho,
            k_beta,
            v: v_hi,
            a: a_hi,
        });
    }
    if !(a_lo > k_beta - 2.0) {
        return Err(StabilityError::LoopAboveKBetaMinus2 {
            k_rho,
            k_beta,
            v: v_lo,
            a: a_lo,
            bound: k_beta - 2.0,
        });
    }
    if !(a_lo > 2.0 * k_beta - 4.0) {
        return Err(StabilityError::LoopAbove2KBetaMinus4 {
            k_rho,
            k_beta,
            v: v_lo,
            a: a_lo,
            bound: 2.0 * k_beta - 4.0,
        });
    }
    let mut warnings = Vec::new();
    let real_bound = k_beta * k_beta / (4.0 * k_rho * g.dt);
    if g.v_max > real_bound {
        warnings.push(StabilityWarning::Eq21RealEigenvalues {
            v_max: g.v_max,
            bound: real_bound,
        });
    }
    const SAMPLES: usize = 100;
    let spectral_radius = (0..=SAMPLES)
        .map(|s| g.v_min + (g.v_max - g.v_min) * s as f64 / SAMPLES as f64)
        .map(|v| loop_spectral_radius(k_rho, k_beta, v, g.dt))
        .fold(0.0, f64::max);
    Ok(LoopReport {
        a_min: a_at(g.v_min),
        a_max: a_at(g.v_max),
        spectral_radius,
        warnings,
    })
}

/// The eigenvalues of the eq. 23 chain matrix for n vehicles (n - 1 phase errors), in closed
/// form: 1 - 2 K_gamma + 2 K_gamma cos(k pi / n), k = 1..n-1.
pub fn chain_eigenvalues(k_gamma: f64, n: usize) -> Vec<f64> {
    (1..n)
        .map(|k| 1.0 - 2.0 * k_gamma + 2.0 * k_gamma * (k as f64 * PI / n as f64).cos())
        .collect()
}

/// Eigenvalues closer than this to +-1 are refused as marginal.
pub const CHAIN_BOUNDARY_TOL: f64 = 1e-12;

/// The phase chain for n vehicles: every eigenvalue strictly inside (-1, 1).
pub fn check_chain(k_gamma: f64, n: usize) -> Result<ChainReport, StabilityError> {
    let mut spectral_radius: f64 = 0.0;
    for (i, lambda) in chain_eigenvalues(k_gamma, n).into_iter().enumerate() {
        // Within 1e-12 of +-1 counts as on the boundary: the closed form's cos rounding
        // (cos(pi/2) is 6e-17, not 0) must not accept a marginal chain.
        if !(lambda.abs() < 1.0 - CHAIN_BOUNDARY_TOL) {
            return Err(StabilityError::PhaseChain {
                k_gamma,
                n,
                k: i + 1,
                eigenvalue: lambda,
            });
        }
        spectral_radius = spectral_radius.max(lambda.abs());
    }
    Ok(ChainReport { n, spectral_radius })
}

/// Both checks for a mission: the loop over [v_min, v_max] and the chain for every cluster size.
pub fn check(
    g: &Gains,
    cluster_sizes: &[usize],
) -> Result<(LoopReport, Vec<ChainReport>), StabilityError> {
    let report = check_loop(g)?;
    let mut sizes: Vec<usize> = cluster_sizes.to_vec();
    sizes.sort_unstable();
    sizes.dedup();
    let chains = sizes
        .into_iter()
        .map(|n| check_chain(g.k_gamma, n))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((report, chains))
}
