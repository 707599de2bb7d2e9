//! The checks of an `[executive]` table against itself and the mission's vehicles.

use estimation::motion::EstimatorConfig;

use super::{ExecutiveConfig, ExecutiveConfigError, MAX_FIX_LATENCY_S, MAX_LAG_COMPENSATION_S};

impl ExecutiveConfig {
    /// The fix latency configured (in either place) and the online estimate's search bound are
    /// within the safety envelope's latency budget: a latency over it would leave no fix fresh.
    fn latency_within_budget(&self) -> Result<(), ExecutiveConfigError> {
        let budget_s = self
            .safety
            .as_ref()
            .map_or(crate::safety::DEFAULT_MAX_FIX_LATENCY_S, |s| {
                s.max_fix_latency_s
            });
        let mut configured = vec![("executive.fix_latency_s", self.fix_latency_s)];
        if let EstimatorConfig::Kalman(k) = &self.estimator {
            configured.push(("executive.estimator.fix_latency_s", k.fix_latency_s));
        }
        if let Some((key, latency_s)) = configured.into_iter().find(|(_, l)| *l > budget_s) {
            return Err(ExecutiveConfigError::LatencyOverBudget {
                key,
                latency_s,
                budget_s,
            });
        }
        match &self.fix_latency_estimate {
            Some(l) if l.max_latency_s > budget_s => {
                Err(ExecutiveConfigError::LatencySearchOverBudget {
                    max_latency_s: l.max_latency_s,
                    budget_s,
                })
            }
            _ => Ok(()),
        }
    }
}

impl ExecutiveConfig {
    /// Checks the table against the mission's vehicle ids.
    pub fn validate(&self, mission_ids: &[u32]) -> Result<(), ExecutiveConfigError> {
        self.validate_numbers()?;
        self.validate_tables()?;
        self.latency_within_budget()?;
        self.validate_fleet_numbers()?;
        self.validate_links()?;
        self.validate_vehicles(mission_ids)
    }

    /// The top-level numbers: latencies, tolerances, the deviation curve, log and command.
    fn validate_numbers(&self) -> Result<(), ExecutiveConfigError> {
        let finite_non_negative = |key, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(ExecutiveConfigError::BadValue {
                    key,
                    value,
                    expected: "finite and >= 0",
                })
            }
        };
        let at_most = |key, value: f64, max: f64, expected| {
            if value.is_finite() && (0.0..=max).contains(&value) {
                Ok(())
            } else {
                Err(ExecutiveConfigError::BadValue {
                    key,
                    value,
                    expected,
                })
            }
        };
        at_most(
            "fix_latency_s",
            self.fix_latency_s,
            MAX_FIX_LATENCY_S,
            "in [0, 60] s",
        )?;
        finite_non_negative("fix_time_tolerance_s", self.fix_time_tolerance_s)?;
        for (k, value) in self.compass_deviation_deg.iter().enumerate() {
            // past a quarter turn the curve no longer maps one heading to one reading
            if !(value.is_finite() && value.abs() <= 45.0) {
                return Err(ExecutiveConfigError::BadValue {
                    key: [
                        "compass_deviation_deg[0] (A)",
                        "compass_deviation_deg[1] (B)",
                        "compass_deviation_deg[2] (C)",
                        "compass_deviation_deg[3] (D)",
                        "compass_deviation_deg[4] (E)",
                    ][k],
                    value: *value,
                    expected: "finite and within +-45 deg",
                });
            }
        }
        at_most(
            "lag_compensation_s",
            self.lag_compensation_s,
            MAX_LAG_COMPENSATION_S,
            "in [0, 60] s",
        )?;
        finite_non_negative("command.heading_lead_s", self.command.heading_lead_s)?;
        if !(self.log.flush_interval_s > 0.0 && self.log.flush_interval_s <= 1.0) {
            return Err(ExecutiveConfigError::BadValue {
                key: "log.flush_interval_s",
                value: self.log.flush_interval_s,
                expected: "in (0, 1] s: a crash may lose at most the last second",
            });
        }
        self.log.validate().map_err(ExecutiveConfigError::Log)?;
        if self.command.timeout_s == 0 || self.command.timeout_s > 120 {
            return Err(ExecutiveConfigError::BadValue {
                key: "command.timeout_s",
                value: self.command.timeout_s as f64,
                expected: "in 1..=120 (the Iver2's limit)",
            });
        }
        Ok(())
    }

    /// The sub-tables that check themselves: estimator, calibration, latency estimate, actuator,
    /// live view and safety (and the fix latency set in only one place).
    fn validate_tables(&self) -> Result<(), ExecutiveConfigError> {
        if let EstimatorConfig::Kalman(k) = &self.estimator {
            if self.fix_latency_s > 0.0 && k.fix_latency_s > 0.0 {
                return Err(ExecutiveConfigError::LatencyTwice {
                    executive: self.fix_latency_s,
                    estimator: k.fix_latency_s,
                });
            }
        }
        self.estimator
            .validate()
            .map_err(|e| ExecutiveConfigError::Estimator(e.to_string()))?;
        if let Some(c) = &self.calibration {
            c.validate()
                .map_err(|e| ExecutiveConfigError::Calibration(e.to_string()))?;
        }
        if let Some(l) = &self.fix_latency_estimate {
            estimation::latency::OnlineLatency::new(l.options())
                .map_err(|e| ExecutiveConfigError::FixLatencyEstimate(e.to_string()))?;
        }
        self.actuator
            .validate()
            .map_err(|e| ExecutiveConfigError::Actuator(e.to_string()))?;
        #[cfg(feature = "shell")]
        if let Some(l) = &self.live {
            l.validate()
                .map_err(|e| ExecutiveConfigError::Live(e.to_string()))?;
        }
        if let Some(s) = &self.safety {
            s.validate()
                .map_err(|e| ExecutiveConfigError::Safety(e.to_string()))?;
        }
        Ok(())
    }

    /// `[executive.fleet]`'s rate, age and clock skew.
    fn validate_fleet_numbers(&self) -> Result<(), ExecutiveConfigError> {
        if let Some(f) = &self.fleet {
            let positive = "finite and > 0";
            let checks = [
                ("rate_hz", f.rate_hz, f.rate_hz > 0.0, positive),
                ("max_age_s", f.max_age_s, f.max_age_s > 0.0, positive),
                (
                    "clock_skew_s",
                    f.clock_skew_s,
                    f.clock_skew_s >= 0.0,
                    "finite and >= 0",
                ),
            ];
            for (key, value, ok, expected) in checks {
                if !(ok && value.is_finite()) {
                    return Err(ExecutiveConfigError::FleetValue {
                        key,
                        value,
                        expected,
                    });
                }
            }
        }
        Ok(())
    }

    /// Each vehicle once, in the mission, with what it needs: a frontseat if real, a fleet
    /// address with a fleet, a target feed for its feed address (and an origin for a fleet).
    fn validate_vehicles(&self, mission_ids: &[u32]) -> Result<(), ExecutiveConfigError> {
        let real = self.vehicles.iter().filter(|v| !v.is_virtual).count();
        if self.origin.is_none() && real > 1 {
            return Err(ExecutiveConfigError::FleetNeedsOrigin { real });
        }
        let mut seen = Vec::new();
        for v in &self.vehicles {
            if seen.contains(&v.id) {
                return Err(ExecutiveConfigError::Duplicate { id: v.id });
            }
            seen.push(v.id);
            if !mission_ids.contains(&v.id) {
                return Err(ExecutiveConfigError::NotInMission {
                    id: v.id,
                    known: mission_ids.to_vec(),
                });
            }
            if !v.is_virtual && v.frontseat.is_none() {
                return Err(ExecutiveConfigError::NoFrontseat { id: v.id });
            }
            if let Some(f) = &v.frontseat {
                f.validate()
                    .map_err(|source| ExecutiveConfigError::Frontseat { id: v.id, source })?;
            }
            if self.fleet.is_some() && !v.is_virtual && v.fleet_address.is_none() {
                return Err(ExecutiveConfigError::NoFleetAddress { id: v.id });
            }
            if self.target_feed.is_none() && v.target_feed_address.is_some() {
                return Err(ExecutiveConfigError::FeedAddressWithoutFeed { id: v.id });
            }
        }
        Ok(())
    }

    /// The origin, the frontseat tables and every address: what `run` would otherwise retry
    /// forever or refuse only once it has started.
    fn validate_links(&self) -> Result<(), ExecutiveConfigError> {
        if let Some(o) = self.origin {
            let ok = (-90.0..=90.0).contains(&o.lat_deg)
                && (-180.0..=180.0).contains(&o.lon_deg)
                && o.alt_m.is_finite();
            if !ok {
                return Err(ExecutiveConfigError::BadOrigin {
                    lat_deg: o.lat_deg,
                    lon_deg: o.lon_deg,
                    alt_m: o.alt_m,
                });
            }
        }
        for v in &self.vehicles {
            if let Some(address) = v.fleet_address {
                let why = if address.port() == 0 {
                    Some("port 0 picks a port at random; peers could not reach it")
                } else if address.ip().is_multicast() {
                    Some("a multicast group is set in executive.fleet.multicast, not here")
                } else {
                    None
                };
                if let Some(why) = why {
                    let id = v.id;
                    return Err(ExecutiveConfigError::FleetAddress { id, address, why });
                }
            }
            if !v.is_virtual {
                if let Some(fc) = self.fleet_link(v.id) {
                    fc.validate()
                        .map_err(|source| ExecutiveConfigError::Fleet {
                            key: "fleet",
                            source,
                        })?;
                }
            }
        }
        if let Some(fc) = &self.target_feed {
            fc.validate()
                .map_err(|source| ExecutiveConfigError::Fleet {
                    key: "target_feed",
                    source,
                })?;
        }
        Ok(())
    }
}
