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

/// Settings of the link state machine. A config's `link` table must name
/// `remote_helm_version_major` and `oms_heading_reference`: no default, since a wrong guess
/// scales every `$OMS` depth or turns every heading by the declination (Goby requires the
/// version too). [`Default`] is for code that sets both itself (tests, the simulator's lab).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "Option<LinkToml>")]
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
    /// Required in a config, as Goby requires it ([`Default`]'s 5 is for code only).
    pub remote_helm_version_major: u32,
    /// The north `$OMS` heading is measured from. No driver states it (Goby sends true);
    /// required in a config ([`Default`]'s magnetic is for code only).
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

/// [`LinkConfig`] as a config file gives it: the two unit settings optional, so that their
/// absence (or the table's) is refused by name.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LinkToml {
    poll_period_s: f64,
    osd_fields: Vec<String>,
    no_data_timeout_s: f64,
    resend_fraction: f64,
    min_command_interval_s: f64,
    mode_accepts_commands: ModePolicy,
    remote_helm_version_major: Option<u32>,
    oms_heading_reference: Option<HeadingReference>,
    omstart_ack_timeout_s: f64,
    omstart_attempts: u32,
    omstop_resend_s: f64,
    omstop_attempts: u32,
    ojw_ack_timeout_s: f64,
}

impl Default for LinkToml {
    fn default() -> Self {
        let d = LinkConfig::default();
        LinkToml {
            poll_period_s: d.poll_period_s,
            osd_fields: d.osd_fields,
            no_data_timeout_s: d.no_data_timeout_s,
            resend_fraction: d.resend_fraction,
            min_command_interval_s: d.min_command_interval_s,
            mode_accepts_commands: d.mode_accepts_commands,
            remote_helm_version_major: None,
            oms_heading_reference: None,
            omstart_ack_timeout_s: d.omstart_ack_timeout_s,
            omstart_attempts: d.omstart_attempts,
            omstop_resend_s: d.omstop_resend_s,
            omstop_attempts: d.omstop_attempts,
            ojw_ack_timeout_s: d.ojw_ack_timeout_s,
        }
    }
}

/// Why a `link` table is refused: a required key missing, named with its allowed values.
pub const VERSION_REQUIRED: &str = "link.remote_helm_version_major is required (no default): \
     the vehicle's Remote Helm major version, an integer in 1..=99; below 5 (e.g. 3, the Rev \
     3.5-3.7 manuals of the Iver2) $OMS depth is in feet, from 5 on in metres";
/// See [`VERSION_REQUIRED`].
pub const HEADING_REQUIRED: &str = "link.oms_heading_reference is required (no default): \
     \"magnetic\" or \"true\", the north $OMS headings are measured from";

/// The `$OSD` letters every link asks for, and what is lost without each.
const OSD_FIELDS_NEEDED: [(&str, &str); 4] = [
    ("G", "without $GPRMC there is no fix"),
    ("C", "without $C there is no heading"),
    (
        "S",
        "without $OSI the mode is unknown and nothing is commanded",
    ),
    (
        "P",
        "without $OPI no battery or leak fault is seen (Goby and PeRL ask for it)",
    ),
];

impl TryFrom<Option<LinkToml>> for LinkConfig {
    type Error = String;
    fn try_from(t: Option<LinkToml>) -> Result<Self, String> {
        let t = t.unwrap_or_default();
        let Some(remote_helm_version_major) = t.remote_helm_version_major else {
            return Err(VERSION_REQUIRED.into());
        };
        let Some(oms_heading_reference) = t.oms_heading_reference else {
            return Err(HEADING_REQUIRED.into());
        };
        for (letter, why) in OSD_FIELDS_NEEDED {
            if !t.osd_fields.iter().any(|f| f == letter) {
                return Err(format!(
                    "link.osd_fields = {:?} lacks \"{letter}\": {why}",
                    t.osd_fields
                ));
            }
        }
        Ok(LinkConfig {
            poll_period_s: t.poll_period_s,
            osd_fields: t.osd_fields,
            no_data_timeout_s: t.no_data_timeout_s,
            resend_fraction: t.resend_fraction,
            min_command_interval_s: t.min_command_interval_s,
            mode_accepts_commands: t.mode_accepts_commands,
            remote_helm_version_major,
            oms_heading_reference,
            omstart_ack_timeout_s: t.omstart_ack_timeout_s,
            omstart_attempts: t.omstart_attempts,
            omstop_resend_s: t.omstop_resend_s,
            omstop_attempts: t.omstop_attempts,
            ojw_ack_timeout_s: t.ojw_ack_timeout_s,
        })
    }
}

impl LinkConfig {
    /// The units `$OMS` goes out in, in words (`circum preflight` prints them).
    pub fn units(&self) -> String {
        let depth = match DepthUnit::of_version(self.remote_helm_version_major) {
            DepthUnit::Feet => "feet",
            DepthUnit::Metres => "metres",
        };
        let heading = match self.oms_heading_reference {
            HeadingReference::Magnetic => "magnetic",
            HeadingReference::True => "true (magnetic + the $OSI declination)",
        };
        format!(
            "Remote Helm {}: $OMS depth in {depth}, heading {heading}",
            self.remote_helm_version_major
        )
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
