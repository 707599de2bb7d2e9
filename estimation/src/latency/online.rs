//! The online latency estimate: the offline fit ([`super::estimate_gps_latency`]) over a sliding
//! window of fixes and headings, refitted every few seconds.

use std::collections::VecDeque;

use super::{estimate_gps_latency, LatencyError, LatencyEstimate, LatencyOptions};
use crate::motion::{HeadingSample, PositionFix};

/// Settings of the online estimate ([`OnlineLatency`]).
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineLatencyOptions {
    pub fit: LatencyOptions,
    /// Seconds of fixes and headings kept (the sliding window).
    pub window_s: f64,
    /// Seconds between refits.
    pub refit_every_s: f64,
    /// Most samples of each kind kept, whatever their rate (bounds memory).
    pub max_samples: usize,
}

impl Default for OnlineLatencyOptions {
    fn default() -> Self {
        OnlineLatencyOptions {
            fit: LatencyOptions::default(),
            window_s: 600.0,
            refit_every_s: 10.0,
            max_samples: 8192,
        }
    }
}

/// The latency tracked online: fixes (at their receive times) and headings in a sliding window,
/// refitted every `refit_every_s`. The estimate in use changes only on a fit that identifies it
/// (a steady circle keeps the last one).
#[derive(Debug, Clone)]
pub struct OnlineLatency {
    options: OnlineLatencyOptions,
    fixes: VecDeque<PositionFix>,
    headings: VecDeque<HeadingSample>,
    last_fit_t: Option<f64>,
    estimate: Option<LatencyEstimate>,
    last_error: Option<LatencyError>,
}

impl OnlineLatency {
    pub fn new(options: OnlineLatencyOptions) -> Result<Self, LatencyError> {
        options.fit.validate()?;
        let window_needed = options.fit.max_latency_s + 4.0 * options.fit.secant_s;
        if !(options.window_s.is_finite() && options.window_s > window_needed) {
            return Err(LatencyError::BadOption {
                key: "window_s",
                value: options.window_s,
                expected: "finite and longer than max_latency_s + 4 secant_s",
            });
        }
        if !(options.refit_every_s > 0.0 && options.refit_every_s.is_finite()) {
            return Err(LatencyError::BadOption {
                key: "refit_every_s",
                value: options.refit_every_s,
                expected: "finite and > 0",
            });
        }
        Ok(OnlineLatency {
            options,
            fixes: VecDeque::new(),
            headings: VecDeque::new(),
            last_fit_t: None,
            estimate: None,
            last_error: None,
        })
    }

    /// A fix's position stamped with its receive time.
    pub fn on_fix(&mut self, received: PositionFix) {
        if self.fixes.back().is_none_or(|f| received.t > f.t) {
            self.fixes.push_back(received);
        }
        Self::trim(&mut self.fixes, received.t, &self.options);
    }

    pub fn on_heading(&mut self, h: HeadingSample) {
        if self.headings.back().is_none_or(|p| h.t > p.t) {
            self.headings.push_back(h);
        }
        Self::trim(&mut self.headings, h.t, &self.options);
    }

    fn trim<T: Timed>(q: &mut VecDeque<T>, now: f64, o: &OnlineLatencyOptions) {
        while q.front().is_some_and(|s| s.t() < now - o.window_s) || q.len() > o.max_samples {
            q.pop_front();
        }
    }

    /// Refits if one is due at `now`; returns the new estimate when a refit identified one.
    pub fn poll(&mut self, now: f64) -> Option<LatencyEstimate> {
        if self
            .last_fit_t
            .is_some_and(|t| now - t < self.options.refit_every_s)
        {
            return None;
        }
        self.last_fit_t = Some(now);
        let (fixes, headings) = (
            self.fixes.make_contiguous(),
            self.headings.make_contiguous(),
        );
        match estimate_gps_latency(fixes, headings, &self.options.fit) {
            Ok(e) => {
                self.estimate = Some(e);
                self.last_error = None;
                Some(e)
            }
            Err(e) => {
                self.last_error = Some(e);
                None
            }
        }
    }

    /// The last identified estimate.
    pub fn estimate(&self) -> Option<LatencyEstimate> {
        self.estimate
    }

    /// Why the last refit identified nothing, if it did not.
    pub fn last_error(&self) -> Option<&LatencyError> {
        self.last_error.as_ref()
    }

    /// Samples held now (fixes, headings).
    pub fn held(&self) -> (usize, usize) {
        (self.fixes.len(), self.headings.len())
    }
}

trait Timed {
    fn t(&self) -> f64;
}
impl Timed for PositionFix {
    fn t(&self) -> f64 {
        self.t
    }
}
impl Timed for HeadingSample {
    fn t(&self) -> f64 {
        self.t
    }
}
