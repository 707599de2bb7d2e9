//! What the frontseat link is told to do and how: the helm commands (`$OMP` bytes or a course
//! for `$OMS`), which modes accept commands, and the link's timing and protocol settings.

use crate::sentence::{AckType, DepthUnit, HeadingReference, Mode, Omp, Oms, Sentence};

/// Which `$OSI` modes accept backseat commands (Goby's `mode_assignments`). The defaults are
/// Goby's and the protocol page's: N, Mp, M, A and W accept; S (stopped) and P (park: the
/// frontseat in control) do not. Bench notes say `$OMS` after starting a park mission takes over
/// on some firmware, so `park` is a setting. A mode no table names never accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModePolicy {
    pub normal: bool,
    pub stopped: bool,
    pub park: bool,
    pub manual_park: bool,
    pub manual_override: bool,
    pub servo: bool,
    pub mission: bool,
}

impl Default for ModePolicy {
    fn default() -> Self {
        ModePolicy {
            normal: true,
            stopped: false,
            park: false,
            manual_park: true,
            manual_override: true,
            servo: true,
            mission: true,
        }
    }
}

impl ModePolicy {
    /// Whether the vehicle takes backseat commands in `mode`; never for an unknown mode.
    pub fn accepts(&self, mode: &Mode) -> bool {
        match mode {
            Mode::Normal => self.normal,
            Mode::Stopped => self.stopped,
            Mode::Park => self.park,
            Mode::ManualPark => self.manual_park,
            Mode::ManualOverride => self.manual_override,
            Mode::Servo => self.servo,
            Mode::Mission => self.mission,
            Mode::Unknown(_) => false,
        }
    }
}

/// A course for the UVC's own autopilot, in the backseat's units; the link writes it as the
/// `$OMS` the configured Remote Helm version and heading reference expect.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Course {
    /// Magnetic heading (deg), as `$C` reports it.
    pub heading_magnetic_deg: f64,
    /// Metres below the surface.
    pub depth_m: f64,
    pub max_pitch_deg: f64,
    pub speed_kn: f64,
    pub timeout_s: u32,
}

/// Settings of the link state machine.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// `$OSD` poll period (s).
    pub poll_period_s: f64,
    /// The letters asked for in each `$OSD`. The default is Goby's `G,C,S,P`: `P` (power) is
    /// what brings `$OPI`, the battery state and the leak flag.
    pub osd_fields: Vec<String>,
    /// No valid sentence for longer than this raises `NoData` and stops commanding (s).
    pub no_data_timeout_s: f64,
    /// A held command is re-sent after this fraction of its own timeout.
    pub resend_fraction: f64,
    /// Commands are never sent closer together than this (s); a new command waits for it.
    pub min_command_interval_s: f64,
    /// Which `$OSI` modes accept commands (replaces `command_while_parked`).
    pub mode_accepts_commands: ModePolicy,
    /// Remote Helm major version: from 5 on `$OMS` depth is in metres, before in feet (Goby).
    /// Goby requires it; the default is 5 because a wrong guess then errs shallow (a 3 m
    /// command read as feet is 0.9 m; the other way round, 3 m would become 9.8 m).
    pub remote_helm_version_major: u32,
    /// The north `$OMS` heading is measured from. No driver states it (unconfirmed); the
    /// default is magnetic, the reference of the `$C` heading and the UVC's own compass.
    pub oms_heading_reference: HeadingReference,
    /// `$OMSTART` waits this long for its `$ACK`, then the `$OSI` mode decides (PeRL: about 3 s).
    pub omstart_ack_timeout_s: f64,
    /// `$OMSTART` timeouts in all (so sends at most); then the start has failed.
    pub omstart_attempts: u32,
    /// `$OMSTOP` is re-sent at this period until acknowledged (PeRL: 2 s).
    pub omstop_resend_s: f64,
    /// `$OMSTOP` is sent at most this many times; then the stop has failed (an end of run
    /// waits at most `omstop_resend_s` x this).
    pub omstop_attempts: u32,
    /// `$OJW` waits this long for its `$ACK`.
    pub ojw_ack_timeout_s: f64,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            poll_period_s: 1.0,
            osd_fields: ["G", "C", "S", "P"].map(String::from).to_vec(),
            no_data_timeout_s: 10.0,
            resend_fraction: 0.5,
            min_command_interval_s: 0.2,
            mode_accepts_commands: ModePolicy::default(),
            remote_helm_version_major: 5,
            oms_heading_reference: HeadingReference::Magnetic,
            omstart_ack_timeout_s: 3.0,
            omstart_attempts: 3,
            omstop_resend_s: 2.0,
            omstop_attempts: 10,
            ojw_ack_timeout_s: 3.0,
        }
    }
}

/// A helm command the backseat holds (re-sends) until it gives another or releases.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum HelmCommand {
    /// `$OMP`: raw fins and motor.
    Primitive(Omp),
    /// `$OMS` as given: heading, depth (in the version's unit) and speed, sent unchanged.
    Servo(Oms),
    /// `$OMS` from a [`Course`]: depth in the Remote Helm version's unit, heading in the
    /// configured reference.
    Course(Course),
}

impl HelmCommand {
    /// The `$ACK` type that answers this command.
    pub fn ack_type(&self) -> AckType {
        match self {
            HelmCommand::Primitive(_) => AckType::Omp,
            HelmCommand::Servo(_) | HelmCommand::Course(_) => AckType::Oms,
        }
    }
    pub fn timeout_s(&self) -> u32 {
        match self {
            HelmCommand::Primitive(c) => c.timeout_s,
            HelmCommand::Servo(c) => c.timeout_s,
            HelmCommand::Course(c) => c.timeout_s,
        }
    }
    /// The sentence under `config`, with `declination_deg` (east positive) from the last
    /// `$OSI`; None for a course in true heading while the declination is unknown.
    pub fn sentence_for(
        &self,
        config: &LinkConfig,
        declination_deg: Option<f64>,
    ) -> Option<Sentence> {
        Some(match self {
            HelmCommand::Primitive(c) => Sentence::Omp(*c),
            HelmCommand::Servo(c) => Sentence::Oms(*c),
            HelmCommand::Course(c) => Sentence::Oms(config.oms(c, declination_deg)?),
        })
    }
}

impl LinkConfig {
    /// The `$OMS` of a course: depth in the Remote Helm version's unit, heading in the
    /// configured reference (true = magnetic + declination, east positive). None when a true
    /// heading is wanted and the declination is unknown.
    pub fn oms(&self, c: &Course, declination_deg: Option<f64>) -> Option<Oms> {
        let heading = match self.oms_heading_reference {
            HeadingReference::Magnetic => c.heading_magnetic_deg,
            HeadingReference::True => c.heading_magnetic_deg + declination_deg?,
        };
        Some(Oms {
            heading_deg: heading.rem_euclid(360.0),
            depth: DepthUnit::of_version(self.remote_helm_version_major).from_metres(c.depth_m),
            max_pitch_deg: c.max_pitch_deg,
            speed_kn: c.speed_kn,
            timeout_s: c.timeout_s,
        })
    }
}
