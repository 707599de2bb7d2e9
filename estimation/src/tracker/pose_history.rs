//! A bounded history of the observer's own poses, so each ping can be stamped with the pose at
//! its time of reception.

use std::collections::VecDeque;

use message_text::Num;
use serde::{Deserialize, Serialize};

use super::ObserverPose;
use crate::heading::wrap_pi;

/// One pose of the observer at time `t` (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimedPose {
    pub t: f64,
    pub pose: ObserverPose,
}

/// Why a pose was not added.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum PoseRejected {
    #[error("pose at t = {} s has a non-finite value", Num(*.t))]
    NonFinite { t: f64 },
    #[error("pose at t = {} s is not after the newest one (t = {} s)", Num(*.t), Num(*.newest))]
    OutOfOrder { t: f64, newest: f64 },
}

/// The observer's poses over the last `span_s` seconds (and at most `capacity` of them), in time
/// order. [`PoseHistory::at`] interpolates between the two poses around a time (yaw along the
/// shorter arc) and refuses times outside the history.
#[derive(Debug, Clone)]
pub struct PoseHistory {
    span_s: f64,
    capacity: usize,
    poses: VecDeque<TimedPose>,
}

impl PoseHistory {
    /// `span_s`: how far back poses are kept (a non-finite or negative span keeps only the newest);
    /// `capacity`: the most poses kept (at least 2).
    pub fn new(span_s: f64, capacity: usize) -> PoseHistory {
        PoseHistory {
            span_s: if span_s.is_finite() {
                span_s.max(0.0)
            } else {
                0.0
            },
            capacity: capacity.max(2),
            poses: VecDeque::new(),
        }
    }

    /// Adds the pose at `t`, which must be after the newest; drops the poses that fall out of the
    /// span or the capacity.
    pub fn push(&mut self, t: f64, pose: ObserverPose) -> Result<(), PoseRejected> {
        if ![t, pose.x, pose.y, pose.yaw].iter().all(|v| v.is_finite()) {
            return Err(PoseRejected::NonFinite { t });
        }
        if let Some(newest) = self.poses.back() {
            if t <= newest.t {
                return Err(PoseRejected::OutOfOrder {
                    t,
                    newest: newest.t,
                });
            }
        }
        self.poses.push_back(TimedPose { t, pose });
        while self.poses.len() > self.capacity
            || self.poses.front().is_some_and(|p| p.t < t - self.span_s)
        {
            self.poses.pop_front();
        }
        Ok(())
    }

    /// The pose at `t`, interpolated; `None` before the oldest or after the newest pose kept.
    pub fn at(&self, t: f64) -> Option<ObserverPose> {
        let first = self.poses.front()?;
        let last = self.poses.back()?;
        if !(t >= first.t && t <= last.t) {
            return None;
        }
        let i = self.poses.partition_point(|p| p.t < t);
        let b = self.poses.get(i)?;
        if b.t == t || i == 0 {
            return Some(b.pose);
        }
        let a = self.poses[i - 1];
        let f = (t - a.t) / (b.t - a.t);
        Some(ObserverPose {
            x: a.pose.x + f * (b.pose.x - a.pose.x),
            y: a.pose.y + f * (b.pose.y - a.pose.y),
            yaw: wrap_pi(a.pose.yaw + f * wrap_pi(b.pose.yaw - a.pose.yaw)),
        })
    }

    /// The oldest and newest times kept.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((self.poses.front()?.t, self.poses.back()?.t))
    }

    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }
}
