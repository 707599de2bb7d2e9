//! Value checks of the mission file: every out-of-range value becomes a [`Problem`] naming its key.

use std::f64::consts::PI;

use message_text::Num;

use super::{
    DistributionConfig, MissionConfig, Problem, TargetGroupConfig, MAX_COORD_M, MAX_DT_S,
    MAX_DURATION_S, MAX_GROUP_POINTS, MAX_STEPS, MAX_STEP_VEHICLES, MAX_TARGET_SPEED,
    MAX_TARGET_TURN_RATE, MAX_TAU, MAX_TOTAL_POINTS,
};

impl MissionConfig {
    /// Every value-range problem of the file, each naming its key.
    pub fn value_problems(&self) -> Vec<Problem> {
        let mut p = Problems::default();
        self.control_problems(&mut p);
        self.formation_problems(&mut p);
        self.tolerance_problems(&mut p);
        self.vehicle_problems(&mut p);
        self.target_problems(&mut p);
        self.size_problems(&mut p);
        p.0
    }

    /// The problems of `duration` and the `[control]` table, and of the steps they make.
    fn control_problems(&self, p: &mut Problems) {
        p.positive("duration", self.duration);
        p.at_most(
            "duration",
            self.duration,
            MAX_DURATION_S,
            "s (about 116 days)",
        );
        let c = &self.control;
        p.positive("control.k_rho", c.k_rho);
        p.positive("control.k_beta", c.k_beta);
        p.positive("control.k_gamma", c.k_gamma);
        p.positive("control.v_min", c.v_min);
        p.positive("control.v_nom", c.v_nom);
        p.positive("control.v_max", c.v_max);
        p.positive("control.dt", c.dt);
        p.at_most("control.dt", c.dt, MAX_DT_S, "s");
        if c.v_min.is_finite() && c.v_max.is_finite() && c.v_min > c.v_max {
            p.push(
                "control.v_min",
                format!("v_min = {} is above v_max = {}", Num(c.v_min), Num(c.v_max)),
            );
        }
        if c.v_nom < c.v_min || c.v_nom > c.v_max {
            p.push(
                "control.v_nom",
                format!(
                    "v_nom = {} is outside [v_min, v_max] = [{}, {}]",
                    Num(c.v_nom),
                    Num(c.v_min),
                    Num(c.v_max)
                ),
            );
        }
        if self.duration <= MAX_DURATION_S && c.dt.is_finite() && c.dt > 0.0 {
            let steps = self.duration / c.dt;
            if steps > MAX_STEPS {
                p.push(
                    "duration",
                    format!(
                        "duration / dt = {} steps is more than the {MAX_STEPS:.0} allowed",
                        Num(steps.round())
                    ),
                );
            }
        }
    }

    /// The problems of the `[formation]` table's values (its `tau` is a size: see `size_problems`).
    fn formation_problems(&self, p: &mut Problems) {
        let f = &self.formation;
        p.positive("formation.radius", f.radius);
        p.at_most("formation.radius", f.radius, MAX_COORD_M, "m");
        p.positive("formation.rho_o", f.rho_o);
        if f.rho_o.is_finite() && f.radius.is_finite() && f.rho_o >= f.radius {
            p.push(
                "formation.rho_o",
                format!(
                    "rho_o = {} must be below formation.radius = {} (sec. 2.2: rho <= rho_o < R_des)",
                    Num(f.rho_o),
                    Num(f.radius)
                ),
            );
        }
        if let Some(offset) = f.phase_offset {
            if !(offset.is_finite() && offset > 0.0 && offset <= 2.0 * PI) {
                p.push(
                    "formation.phase_offset",
                    format!("phase_offset = {} must be in (0, 2 pi]", Num(offset)),
                );
            }
        }
        p.positive("formation.wait_timeout", f.wait_timeout);
        if let Some(v) = f.transit_speed {
            p.positive("formation.transit_speed", v);
        }
        if let Some(w) = f.omega_max {
            p.positive("formation.omega_max", w);
        }
        if let Some(d) = f.min_standoff {
            p.positive("formation.min_standoff", d);
            if d.is_finite() && f.radius.is_finite() && d >= f.radius {
                p.push(
                    "formation.min_standoff",
                    format!(
                        "min_standoff = {} must be below formation.radius = {}",
                        Num(d),
                        Num(f.radius)
                    ),
                );
            }
        }
    }

    /// The problems of the `[tolerances]` table.
    fn tolerance_problems(&self, p: &mut Problems) {
        p.positive("tolerances.rho", self.tolerances.rho);
        p.positive("tolerances.beta", self.tolerances.beta);
        p.positive("tolerances.e", self.tolerances.e);
    }

    /// The problems of the `[[vehicles]]`: none, a repeated id, a bad pose or radius.
    fn vehicle_problems(&self, p: &mut Problems) {
        let rho_o = self.formation.rho_o;
        if self.vehicles.is_empty() {
            p.push("vehicles", "at least one vehicle is needed".into());
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            if let Some(j) = self.vehicles[..i].iter().position(|w| w.id == v.id) {
                p.push(
                    format!("vehicles[{i}].id"),
                    format!("id {} is already used by vehicles[{j}]", v.id),
                );
            }
            if let Some(pose) = v.pose {
                p.coordinate(format!("vehicles[{i}].pose.x"), pose.x);
                p.coordinate(format!("vehicles[{i}].pose.y"), pose.y);
                p.finite(format!("vehicles[{i}].pose.theta"), pose.theta);
            }
            if let Some(r) = v.radius {
                p.positive(format!("vehicles[{i}].radius"), r);
                p.at_most(format!("vehicles[{i}].radius"), r, MAX_COORD_M, "m");
                if r.is_finite() && rho_o.is_finite() && r <= rho_o {
                    p.push(
                        format!("vehicles[{i}].radius"),
                        format!(
                            "radius = {} must be above formation.rho_o = {}",
                            Num(r),
                            Num(rho_o)
                        ),
                    );
                }
            }
        }
    }

    /// The problems of the `[[targets]]` groups, each and all together.
    fn target_problems(&self, p: &mut Problems) {
        if self.targets.is_empty() {
            p.push("targets", "at least one target group is needed".into());
        }
        for (i, g) in self.targets.iter().enumerate() {
            g.problems(&format!("targets[{i}]"), self.duration, p);
        }
        let total: usize = self
            .targets
            .iter()
            .map(|g| {
                let given = g.points.as_ref().map_or(0, Vec::len);
                let drawn = match &g.distribution {
                    Some(
                        DistributionConfig::Gaussian { count, .. }
                        | DistributionConfig::Disc { count, .. }
                        | DistributionConfig::Ring { count, .. }
                        | DistributionConfig::Line { count, .. },
                    ) => *count,
                    None => 0,
                };
                given.saturating_add(drawn)
            })
            .fold(0usize, usize::saturating_add);
        if total > MAX_TOTAL_POINTS {
            p.push(
                "targets",
                format!("{total} target points in all is more than the {MAX_TOTAL_POINTS} allowed"),
            );
        }
    }

    /// The problems of the mission's size: `formation.tau`, and steps times vehicles.
    fn size_problems(&self, p: &mut Problems) {
        if let Some(tau) = self.formation.tau.filter(|t| *t > MAX_TAU) {
            p.push(
                "formation.tau",
                format!("tau = {tau} steps is more than the {MAX_TAU} allowed"),
            );
        }
        let steps = self.steps() as f64;
        let step_vehicles = steps * self.n() as f64;
        if steps <= MAX_STEPS && step_vehicles > MAX_STEP_VEHICLES {
            p.push(
                "duration",
                format!(
                    "{steps:.0} steps x {} vehicles = {step_vehicles:.3e} is more than the {MAX_STEP_VEHICLES:.0e} allowed",
                    self.n()
                ),
            );
        }
    }
}

impl TargetGroupConfig {
    /// The problems of one `[[targets]]` group, keyed under `key` (jumps must be within `duration`).
    fn problems(&self, key: &str, duration: f64, p: &mut Problems) {
        match (&self.points, &self.distribution) {
            (Some(_), Some(_)) => p.push(
                key,
                "give either `points` or `distribution`, not both".into(),
            ),
            (None, None) => p.push(
                key,
                "give `points = [[x, y], ...]` or a `distribution`".into(),
            ),
            _ => {}
        }
        if let Some(points) = &self.points {
            if points.is_empty() {
                p.push(format!("{key}.points"), "the list is empty".into());
            }
            for (j, q) in points.iter().enumerate() {
                p.point(format!("{key}.points[{j}]"), *q);
            }
        }
        if let Some(d) = &self.distribution {
            d.problems(&format!("{key}.distribution"), p);
        }
        if let Some(m) = self.motion {
            p.magnitude(format!("{key}.motion.v"), m.v, MAX_TARGET_SPEED, "m/s");
            p.finite(format!("{key}.motion.theta"), m.theta);
            p.magnitude(
                format!("{key}.motion.omega"),
                m.omega,
                MAX_TARGET_TURN_RATE,
                "rad/s",
            );
        }
        self.jump_problems(key, duration, p);
    }

    /// The problems of the group's `jumps`: each after the one before and within `duration`.
    fn jump_problems(&self, key: &str, duration: f64, p: &mut Problems) {
        let mut last = 0.0;
        for (j, jump) in self.jumps.iter().enumerate() {
            let jk = format!("{key}.jumps[{j}]");
            if !(jump.t.is_finite() && jump.t > last && jump.t <= duration) {
                p.push(
                    format!("{jk}.t"),
                    format!(
                        "t = {} must be after {} (the previous jump or the start) and not after duration = {}",
                        Num(jump.t),
                        Num(last),
                        Num(duration)
                    ),
                );
            }
            if jump.t.is_finite() {
                last = jump.t.max(last);
            }
            p.point(format!("{jk}.to"), jump.to);
        }
    }
}

impl DistributionConfig {
    /// The problems of one group's `distribution` table, keyed under `dk`.
    fn problems(&self, dk: &str, p: &mut Problems) {
        match self {
            DistributionConfig::Gaussian { center, sigma, .. } => {
                p.point(format!("{dk}.center"), *center);
                let length = |s: f64| s.is_finite() && (0.0..=MAX_COORD_M).contains(&s);
                if !(length(sigma[0]) && length(sigma[1])) {
                    p.push(
                        format!("{dk}.sigma"),
                        format!(
                            "sigma = [{}, {}] must be in [0, {}] m",
                            Num(sigma[0]),
                            Num(sigma[1]),
                            Num(MAX_COORD_M)
                        ),
                    );
                }
            }
            DistributionConfig::Disc { center, radius, .. } => {
                p.point(format!("{dk}.center"), *center);
                p.positive(format!("{dk}.radius"), *radius);
                p.at_most(format!("{dk}.radius"), *radius, MAX_COORD_M, "m");
            }
            DistributionConfig::Ring {
                center,
                radius,
                width,
                ..
            } => {
                p.point(format!("{dk}.center"), *center);
                p.positive(format!("{dk}.radius"), *radius);
                p.at_most(format!("{dk}.radius"), *radius, MAX_COORD_M, "m");
                if !(width.is_finite() && *width >= 0.0 && *width <= 2.0 * radius) {
                    p.push(
                        format!("{dk}.width"),
                        format!(
                            "width = {} must be in [0, 2 radius = {}]",
                            Num(*width),
                            Num(2.0 * radius)
                        ),
                    );
                }
            }
            DistributionConfig::Line {
                from, to, jitter, ..
            } => {
                p.point(format!("{dk}.from"), *from);
                p.point(format!("{dk}.to"), *to);
                if !(jitter.is_finite() && (0.0..=MAX_COORD_M).contains(jitter)) {
                    p.push(
                        format!("{dk}.jitter"),
                        format!(
                            "jitter = {} must be in [0, {}] m",
                            Num(*jitter),
                            Num(MAX_COORD_M)
                        ),
                    );
                }
            }
        }
        let count = self.count();
        if count == 0 || count > MAX_GROUP_POINTS {
            p.push(
                format!("{dk}.count"),
                format!("count = {count} must be in 1..={MAX_GROUP_POINTS}"),
            );
        }
    }
}

/// Collects problems with small helpers for the common checks.
#[derive(Default)]
struct Problems(Vec<Problem>);

impl Problems {
    fn push(&mut self, key: impl Into<String>, message: String) {
        self.0.push(Problem {
            key: key.into(),
            message,
        });
    }

    fn positive(&mut self, key: impl Into<String>, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            let key = key.into();
            let name = key.rsplit('.').next().unwrap_or(&key).to_string();
            self.push(
                key,
                format!("{name} = {} must be a finite number > 0", Num(value)),
            );
        }
    }

    fn finite(&mut self, key: impl Into<String>, value: f64) {
        if !value.is_finite() {
            let key = key.into();
            let name = key.rsplit('.').next().unwrap_or(&key).to_string();
            self.push(key, format!("{name} = {} must be finite", Num(value)));
        }
    }

    /// A point of the ENU plane: finite, each coordinate within [`MAX_COORD_M`] of the origin.
    fn point(&mut self, key: impl Into<String>, q: [f64; 2]) {
        let (x, y) = (Num(q[0]), Num(q[1]));
        if !(q[0].is_finite() && q[1].is_finite()) {
            self.push(key, format!("[{x}, {y}] is not a finite point"));
        } else if q[0].abs() > MAX_COORD_M || q[1].abs() > MAX_COORD_M {
            let max = Num(MAX_COORD_M);
            self.push(
                key,
                format!("[{x}, {y}] is more than {max} m from the origin (each coordinate in [-{max}, {max}])"),
            );
        }
    }

    /// One coordinate: finite and within [`MAX_COORD_M`] of the origin.
    fn coordinate(&mut self, key: impl Into<String>, value: f64) {
        self.magnitude(key, value, MAX_COORD_M, "m");
    }

    /// Finite with |value| <= max (the unit for the message).
    fn magnitude(&mut self, key: impl Into<String>, value: f64, max: f64, unit: &str) {
        if !(value.is_finite() && value.abs() <= max) {
            let key = key.into();
            let name = key.rsplit('.').next().unwrap_or(&key).to_string();
            let (v, m) = (Num(value), Num(max));
            self.push(key, format!("{name} = {v} must be in [-{m}, {m}] {unit}"));
        }
    }

    /// At most `max` (only said of a finite value: `positive` speaks of the others).
    fn at_most(&mut self, key: impl Into<String>, value: f64, max: f64, unit: &str) {
        if value.is_finite() && value > max {
            let key = key.into();
            let name = key.rsplit('.').next().unwrap_or(&key).to_string();
            let (v, m) = (Num(value), Num(max));
            self.push(key, format!("{name} = {v} must be at most {m} {unit}"));
        }
    }
}
