//! The control laws: turn rate (eq. 16), speed (eq. 22) with chain-end drops, clamps and guards.

use crate::geometry::{wrap_pi, CircleErrors, Direction};
use serde::{Deserialize, Serialize};

/// Controller gains and limits (the paper's Table 1 names). The gains are per-step gains:
/// eq. 16 and 22 divide them by the control period `dt` (the configured one, not a measured one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub k_rho: f64,
    pub k_beta: f64,
    pub k_gamma: f64,
    pub v_nom: f64,
    pub v_min: f64,
    pub v_max: f64,
    pub dt: f64,
}

impl Gains {
    /// Table 1, simulation constants, with dt = 0.1 s.
    pub fn table1_simulation() -> Self {
        Self {
            k_rho: 0.3,
            k_beta: 1.5,
            k_gamma: 0.5,
            v_nom: 2.5,
            v_min: 1.0,
            v_max: 3.0,
            dt: 0.1,
        }
    }

    /// Table 1, field-test constants, with dt = 1 s.
    pub fn table1_field() -> Self {
        Self {
            k_rho: 0.1,
            k_beta: 0.4,
            k_gamma: 0.5,
            v_nom: 0.56,
            v_min: 0.3,
            v_max: 0.8,
            dt: 1.0,
        }
    }

    /// Clamps a speed to [v_min, v_max]; a NaN becomes v_nom clamped.
    pub fn clamp_speed(&self, v: f64) -> f64 {
        if v.is_nan() {
            return self.v_nom.clamp(self.v_min, self.v_max);
        }
        v.clamp(self.v_min, self.v_max)
    }
}

/// Below this cos(beta) (heading far from the tangent) eq. 22 blows up or turns negative:
/// the speed law then commands v_nom clamped instead (paper-notes).
pub const COS_BETA_EPS: f64 = 0.05;

/// The smallest standoff the guard accepts, so the eq. 16 division can never be by zero.
pub const MIN_STANDOFF_FLOOR: f64 = 1e-3;

/// Which guard, if any, shaped a command (logged with every step).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Guard {
    #[default]
    None,
    /// cos(beta) <= COS_BETA_EPS: v = v_nom clamped.
    CosBeta,
    /// Inside the minimum standoff: steering radially away at v_min.
    Standoff,
}

/// The logged guard: none when no guard acted.
impl From<Guard> for Option<telemetry::Guard> {
    fn from(guard: Guard) -> Self {
        match guard {
            Guard::None => None,
            Guard::CosBeta => Some(telemetry::Guard::CosBeta),
            Guard::Standoff => Some(telemetry::Guard::Standoff),
        }
    }
}

/// Eq. 16 as written: omega = -v cos(beta) / (R_des - rho) + K_beta/dt beta + K_rho/dt rho.
/// Clockwise signs; `R_des - rho` (= r) must be positive (see `circle_command` for the guard).
pub fn eq16_turn_rate(g: &Gains, v: f64, rho: f64, beta: f64, r_des: f64) -> f64 {
    let r = r_des - rho;
    -v * beta.cos() / r + g.k_beta / g.dt * beta + g.k_rho / g.dt * rho
}

/// Eq. 16 with the rho feedback term saturated at +-rho_saturation (None: eq. 16 exactly).
/// The feed-forward term keeps the true r; only K_rho/dt rho is limited, so inside the band
/// this is the paper's law and far from the circle the vehicle approaches at a bounded angle
/// instead of commanding turn rates whose per-step turn aliases (|omega dt| near 2 pi).
pub fn turn_rate(
    g: &Gains,
    v: f64,
    rho: f64,
    beta: f64,
    r_des: f64,
    rho_saturation: Option<f64>,
) -> f64 {
    let rho_fb = match rho_saturation {
        Some(s) => rho.clamp(-s.abs(), s.abs()),
        None => rho,
    };
    eq16_turn_rate(g, v, rho, beta, r_des) + g.k_rho / g.dt * (rho_fb - rho)
}

/// The default rho saturation: the rho at which the steady approach angle of the saturated
/// law, beta = K_rho rho / K_beta, reaches pi/3 (60 degrees). Table 1 simulation: 5.24 m.
pub fn default_rho_saturation(g: &Gains) -> Option<f64> {
    let s = std::f64::consts::FRAC_PI_3 * g.k_beta / g.k_rho;
    (s.is_finite() && s > 0.0).then_some(s)
}

/// Eq. 22 as written, unclamped: v = (R_des - rho)/(R_des cos(beta)) (v_nom + R_des K_gamma/dt
/// (e_{i+1} - e_i)). A missing e (chain ends: order 0 has no e_i, order n-1 no e_{i+1}; or a
/// missing peer) is dropped, i.e. counts as 0.
pub fn eq22_speed(
    g: &Gains,
    rho: f64,
    beta: f64,
    r_des: f64,
    e_own: Option<f64>,
    e_next: Option<f64>,
) -> f64 {
    let de = e_next.unwrap_or(0.0) - e_own.unwrap_or(0.0);
    (r_des - rho) / (r_des * beta.cos()) * (g.v_nom + r_des * g.k_gamma / g.dt * de)
}

/// The speed command: eq. 22 clamped to [v_min, v_max], with the cos(beta) guard.
/// Returns the speed and whether the guard acted.
pub fn speed(
    g: &Gains,
    rho: f64,
    beta: f64,
    r_des: f64,
    e_own: Option<f64>,
    e_next: Option<f64>,
) -> (f64, bool) {
    if beta.cos() <= COS_BETA_EPS {
        // Heading far from the tangent: eq. 22 divides by ~0 or goes negative; hold v_nom.
        return (g.clamp_speed(g.v_nom), true);
    }
    (
        g.clamp_speed(eq22_speed(g, rho, beta, r_des, e_own, e_next)),
        false,
    )
}

/// A heading P-law within limits: omega = k (theta_target - theta) wrapped, clamped to +-omega_max.
pub fn heading_law(
    theta: f64,
    theta_target: f64,
    heading_gain: f64,
    omega_max: Option<f64>,
) -> f64 {
    clamp_omega(heading_gain * wrap_pi(theta_target - theta), omega_max)
}

/// Clamps omega to +-omega_max when a limit is given; a NaN becomes 0.
pub fn clamp_omega(omega: f64, omega_max: Option<f64>) -> f64 {
    if omega.is_nan() {
        return 0.0;
    }
    match omega_max {
        Some(m) => omega.clamp(-m.abs(), m.abs()),
        None => omega,
    }
}

/// Everything one circling step needs besides the errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleSettings {
    pub direction: Direction,
    /// This vehicle's desired radius (eq. 16 and 22 use the vehicle's own R_des).
    pub r_des: f64,
    /// Inside this distance of the tracked target the vehicle steers away (floored at
    /// MIN_STANDOFF_FLOOR).
    pub min_standoff: f64,
    /// Heading P-gain (1/s) for the standoff escape.
    pub heading_gain: f64,
    pub omega_max: Option<f64>,
    /// Saturation of eq. 16's rho feedback (see `turn_rate`); None for the paper's law.
    pub rho_saturation: Option<f64>,
}

/// A (v, omega) command and the guard that shaped it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Command {
    pub v: f64,
    pub omega: f64,
    pub guard: Guard,
}

/// One circling command from the errors about the tracked target: eq. 22 for v (guards and
/// clamps), then eq. 16 for omega using `v_turn` (an estimated speed) or, when None, the v just
/// commanded. Counter-clockwise mirrors the sign of omega (beta is already mirrored by
/// `circle_errors`). Inside the minimum standoff the vehicle heads radially out at v_min.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN distance must trip the guard
pub fn circle_command(
    g: &Gains,
    s: &CircleSettings,
    errors: &CircleErrors,
    theta: f64,
    e_own: Option<f64>,
    e_next: Option<f64>,
    v_turn: Option<f64>,
) -> Command {
    let standoff = s.min_standoff.max(MIN_STANDOFF_FLOOR);
    // `!(r >= ..)` also catches a NaN distance.
    if !(errors.r >= standoff) {
        return Command {
            v: g.clamp_speed(g.v_min),
            omega: heading_law(theta, errors.gamma, s.heading_gain, s.omega_max),
            guard: Guard::Standoff,
        };
    }
    let (v, cos_guard) = speed(g, errors.rho, errors.beta, s.r_des, e_own, e_next);
    let v_eq16 = v_turn.unwrap_or(v);
    // Eq. 16 uses the measured r (= R_des - rho), which the guard above keeps >= standoff > 0.
    let omega = s.direction.sign()
        * turn_rate(
            g,
            v_eq16,
            errors.rho,
            errors.beta,
            s.r_des,
            s.rho_saturation,
        );
    Command {
        v,
        omega: clamp_omega(omega, s.omega_max),
        guard: if cos_guard {
            Guard::CosBeta
        } else {
            Guard::None
        },
    }
}
