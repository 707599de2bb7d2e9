//! The frontseat's link task as the shell drives it: the protocol's events in, helm commands and
//! mission requests out, on wall time. The shell knows only this trait and the vehicle seam's
//! [`Frontseat`](crate::vehicle::Frontseat); the Iver2's task ([`Iver2Task`]) is its first
//! implementation, and the one place above the seam that names the Iver2's client.

use std::time::Duration;

use drivers::frontseat::{
    FrontseatClient, FrontseatConfig, FrontseatEvent, HelmCommand, LinkConfig, TaskEnded,
};
use drivers::sentence::{MissionType, OmStart};
use message_text::Num;
use tokio::time::Instant;

use super::log::Logger;

/// A frontseat protocol's running link task.
pub(crate) trait FrontseatTask {
    /// What the task reports (the vehicle seam's `Frontseat::Event`).
    type Event;
    /// What holds the helm (the seam's `Frontseat::Command`).
    type Command;

    /// The next event; `None` once the task has ended.
    async fn next_event(&mut self) -> Option<Self::Event>;
    /// Hold `command` until released or replaced.
    async fn hold(&self, command: Self::Command) -> Result<(), TaskEnded>;
    /// Stop holding the helm.
    async fn release(&self) -> Result<(), TaskEnded>;
    /// Ask the frontseat to start its mission named `mission`, as a normal run.
    async fn start_mission(&self, mission: &str) -> Result<(), TaskEnded>;
    /// Ask the frontseat to stop its mission, until confirmed or given up.
    async fn stop_mission(&self) -> Result<(), TaskEnded>;
    /// Events dropped so far because the shell fell behind.
    fn dropped_events(&self) -> u64;
    /// Wall time the link's own attempts at a start take at most.
    fn start_bound(&self) -> Duration;
    /// Wall time the link's own attempts at a stop take at most.
    fn stop_bound(&self) -> Duration;
    /// Ends the task.
    async fn shutdown(self);
}

/// The Iver2's Remote Helm client, with the (scaled) link settings its attempts run by.
pub(crate) struct Iver2Task {
    pub client: FrontseatClient,
    pub link: LinkConfig,
}

impl Iver2Task {
    /// The task for `config`, logging to `log` at `t0`. A period runs on the answer to the
    /// poll, so the poll runs at the control period `dt`: a slower poll would stretch the
    /// periods the gains and virtual peers assume.
    pub async fn start(
        mut config: FrontseatConfig,
        dt: f64,
        scale: f64,
        t0: f64,
        log: &Logger,
    ) -> Iver2Task {
        if config.link.poll_period_s != dt {
            let message = format!(
                "frontseat poll period {} s set to the control period {} s",
                Num(config.link.poll_period_s),
                Num(dt)
            );
            let numbers = [
                ("configured_s", config.link.poll_period_s),
                ("period_s", dt),
            ];
            log.event(t0, "poll_period_set", &numbers, message).await;
            config.link.poll_period_s = dt;
        }
        // A new command each period must not wait: a 0.2 s interval at dt = 0.1 s held every
        // other one up to 0.1 s (the 113 ms p99 answer-to-command). Half a period still spaces
        // out a burst.
        let most = dt / 2.0;
        if config.link.min_command_interval_s > most {
            let message = format!(
                "frontseat min command interval {} s set to half the control period, {} s",
                Num(config.link.min_command_interval_s),
                Num(most)
            );
            let numbers = [
                ("configured_s", config.link.min_command_interval_s),
                ("interval_s", most),
            ];
            log.event(t0, "min_command_interval_set", &numbers, message)
                .await;
            config.link.min_command_interval_s = most;
        }
        let config = scale_frontseat(config, scale);
        let link = config.link.clone();
        Iver2Task {
            client: FrontseatClient::spawn(config, Instant::now()),
            link,
        }
    }
}

/// The frontseat link runs on wall time: at time scale N every duration it keeps is N times shorter,
/// and the held command is re-sent N times sooner (its timeout is in mission seconds).
pub(crate) fn scale_frontseat(mut c: FrontseatConfig, scale: f64) -> FrontseatConfig {
    let l = &mut c.link;
    l.poll_period_s /= scale;
    l.no_data_timeout_s /= scale;
    l.resend_fraction /= scale;
    l.min_command_interval_s /= scale;
    // The end of a run waits for the `$OMSTOP`'s answer on this clock too.
    l.omstop_resend_s /= scale;
    c.reconnect_initial_s /= scale;
    c.reconnect_max_s /= scale;
    c.silence_reconnect_s = c.silence_reconnect_s.map(|s| s / scale);
    c
}

fn bound(each_s: f64, attempts: u32) -> Duration {
    Duration::try_from_secs_f64(each_s * f64::from(attempts.max(1))).unwrap_or(Duration::MAX)
}

impl FrontseatTask for Iver2Task {
    type Event = FrontseatEvent;
    type Command = HelmCommand;

    async fn next_event(&mut self) -> Option<FrontseatEvent> {
        self.client.next_event().await
    }
    async fn hold(&self, command: HelmCommand) -> Result<(), TaskEnded> {
        self.client.hold(command).await
    }
    async fn release(&self) -> Result<(), TaskEnded> {
        self.client.release().await
    }
    /// `$OMSTART` of `mission` as a normal mission, with every sensor check on.
    async fn start_mission(&self, mission: &str) -> Result<(), TaskEnded> {
        let start = OmStart {
            ignore_gps: false,
            ignore_sounder: false,
            ignore_pressure_cal: false,
            mission_type: MissionType::Normal,
            mission: mission.into(),
            srp: None,
        };
        self.client.start_mission(start).await
    }
    async fn stop_mission(&self) -> Result<(), TaskEnded> {
        self.client.stop_mission().await
    }
    fn dropped_events(&self) -> u64 {
        self.client.dropped_events()
    }
    fn start_bound(&self) -> Duration {
        bound(self.link.omstart_ack_timeout_s, self.link.omstart_attempts)
    }
    fn stop_bound(&self) -> Duration {
        bound(self.link.omstop_resend_s, self.link.omstop_attempts)
    }
    async fn shutdown(self) {
        self.client.shutdown().await
    }
}
