//! The filter's model: propagation through the unicycle (with the command response, the current
//! and the gains) and the Kalman update by a fix or a heading.

use nalgebra::{Matrix2, SMatrix, Vector2};

use super::{
    Covariance, Kalman, KalmanConfig, Measurement, Snapshot, State, CURRENT_E, CURRENT_N,
    DEVIATION, MAX_STEP_S, N, OMEGA, SPEED_GAIN, TURN_GAIN, V, X, Y, YAW,
};
use crate::heading::wrap_pi;

impl Kalman {
    /// Propagates `s` to `t1` (>= s.t) through the unicycle model.
    pub(super) fn propagate(&self, s: &Snapshot, t1: f64, use_commands: bool) -> Snapshot {
        let c = &self.config;
        let mut out = *s;
        while out.t < t1 {
            let dt = (t1 - out.t).min(MAX_STEP_S);
            if dt < 1e-9 {
                break;
            }
            let cmd = if use_commands {
                self.command_at(out.t - c.command.delay_s)
            } else {
                None
            };
            out = self.step(&out, dt, cmd);
        }
        // the summed steps may miss t1 by round-off
        out.t = out.t.max(t1);
        out
    }

    /// One step of `dt` s with `cmd` (v, omega) acting, if any: the mean through the model, the
    /// covariance through its Jacobian plus the process noise.
    fn step(&self, s: &Snapshot, dt: f64, cmd: Option<(f64, f64)>) -> Snapshot {
        let c = &self.config;
        let (x, p) = (&s.x, &s.p);
        let (yaw, v, omega) = (x[YAW], x[V], x[OMEGA]);
        let (s_m, c_m) = (yaw + 0.5 * omega * dt).sin_cos();
        let lag = if cmd.is_some() {
            (-dt / c.command.time_constant_s).exp()
        } else {
            1.0
        };
        let (speed_gain, turn_gain) = (x[SPEED_GAIN], x[TURN_GAIN]);
        let (v_target, omega_target) = cmd.map_or((v, omega), |(v_cmd, omega_cmd)| {
            (speed_gain * v_cmd, turn_gain * omega_cmd)
        });
        let (current_e, current_n) = (x[CURRENT_E], x[CURRENT_N]);
        let next = State::from([
            x[X] + (v * c_m + current_e) * dt,
            x[Y] + (v * s_m + current_n) * dt,
            wrap_pi(yaw + omega * dt),
            v_target + (v - v_target) * lag,
            omega_target + (omega - omega_target) * lag,
            current_e,
            current_n,
            x[DEVIATION],
            speed_gain,
            turn_gain,
        ]);
        let f = jacobian(v, (s_m, c_m), dt, lag, cmd);
        let q = process_noise(c, dt);
        Snapshot {
            t: s.t + dt,
            x: next,
            p: f * p * f.transpose() + q,
        }
    }

    /// Widens the prior on what `m` measures, so a forced acceptance can move the state.
    pub(super) fn widen(&self, s: &mut Snapshot, m: &Measurement) {
        let idx: &[usize] = match m {
            Measurement::Fix { .. } => &[X, Y],
            Measurement::Heading { .. } => &[YAW],
        };
        for &i in idx {
            for j in 0..N {
                s.p[(i, j)] = 0.0;
                s.p[(j, i)] = 0.0;
            }
            s.p[(i, i)] = match m {
                Measurement::Fix { .. } => 1e4,
                Measurement::Heading { .. } => std::f64::consts::PI.powi(2),
            };
        }
    }

    /// The Kalman update of `prior` by `m`; returns the posterior and the Mahalanobis distance.
    pub(super) fn update(&self, prior: &Snapshot, m: &Measurement) -> (Snapshot, f64) {
        let c = &self.config;
        let p = &prior.p;
        let mut post = *prior;
        let d = match *m {
            Measurement::Fix { x, y } => {
                let mut h = SMatrix::<f64, 2, N>::zeros();
                h[(0, X)] = 1.0;
                h[(1, Y)] = 1.0;
                let r = Matrix2::identity() * c.fix_sigma_m.powi(2);
                let innovation = Vector2::new(x - prior.x[X], y - prior.x[Y]);
                let s = h * p * h.transpose() + r;
                let Some(s_inv) = s.try_inverse() else {
                    return (post, f64::INFINITY);
                };
                let k = p * h.transpose() * s_inv;
                let ikh = Covariance::identity() - k * h;
                post.x = prior.x + k * innovation;
                post.p = ikh * p * ikh.transpose() + k * r * k.transpose();
                (innovation.transpose() * s_inv * innovation)[(0, 0)]
                    .max(0.0)
                    .sqrt()
            }
            Measurement::Heading { yaw } => {
                let mut h = SMatrix::<f64, 1, N>::zeros();
                h[YAW] = 1.0;
                h[DEVIATION] = -1.0;
                let r = c.heading_sigma_rad.powi(2);
                let innovation = wrap_pi(yaw - (prior.x[YAW] - prior.x[DEVIATION]));
                let s = (h * p * h.transpose())[(0, 0)] + r;
                let k = p * h.transpose() / s;
                let ikh = Covariance::identity() - k * h;
                post.x = prior.x + k * innovation;
                post.p = ikh * p * ikh.transpose() + k * k.transpose() * r;
                innovation.abs() / s.sqrt()
            }
        };
        post.x[YAW] = wrap_pi(post.x[YAW]);
        (post, d)
    }
}

/// The step's Jacobian: of the mean after `dt` s by the mean before, at speed `v`, with the sine
/// and cosine of the mid-step yaw and the command's lag factor.
fn jacobian(
    v: f64,
    (s_m, c_m): (f64, f64),
    dt: f64,
    lag: f64,
    cmd: Option<(f64, f64)>,
) -> Covariance {
    let mut f = Covariance::identity();
    f[(X, CURRENT_E)] = dt;
    f[(Y, CURRENT_N)] = dt;
    f[(X, YAW)] = -v * dt * s_m;
    f[(X, V)] = dt * c_m;
    f[(X, OMEGA)] = -0.5 * v * dt * dt * s_m;
    f[(Y, YAW)] = v * dt * c_m;
    f[(Y, V)] = dt * s_m;
    f[(Y, OMEGA)] = 0.5 * v * dt * dt * c_m;
    f[(YAW, OMEGA)] = dt;
    f[(V, V)] = lag;
    f[(OMEGA, OMEGA)] = lag;
    if let Some((v_cmd, omega_cmd)) = cmd {
        f[(V, SPEED_GAIN)] = (1.0 - lag) * v_cmd;
        f[(OMEGA, TURN_GAIN)] = (1.0 - lag) * omega_cmd;
    }
    f
}

/// The process noise a step of `dt` s adds; zero on the states `config` does not estimate.
fn process_noise(c: &KalmanConfig, dt: f64) -> Covariance {
    let mut q = Covariance::zeros();
    q[(X, X)] = c.position_noise * dt;
    q[(Y, Y)] = c.position_noise * dt;
    // omega's white noise integrates into the yaw: the usual integrated random-walk block
    q[(YAW, YAW)] = c.yaw_noise * dt + c.turn_rate_noise * dt * dt * dt / 3.0;
    q[(YAW, OMEGA)] = c.turn_rate_noise * dt * dt / 2.0;
    q[(OMEGA, YAW)] = q[(YAW, OMEGA)];
    q[(V, V)] = c.speed_noise * dt;
    q[(OMEGA, OMEGA)] = c.turn_rate_noise * dt;
    if c.max_current_mps > 0.0 {
        q[(CURRENT_E, CURRENT_E)] = c.current_noise * dt;
        q[(CURRENT_N, CURRENT_N)] = c.current_noise * dt;
    }
    if c.max_compass_deviation_deg > 0.0 {
        q[(DEVIATION, DEVIATION)] = c.compass_deviation_noise * dt;
    }
    if c.max_gain_error > 0.0 {
        q[(SPEED_GAIN, SPEED_GAIN)] = c.gain_noise * dt;
        q[(TURN_GAIN, TURN_GAIN)] = c.gain_noise * dt;
    }
    q
}
