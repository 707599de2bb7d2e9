//! The bench check's result: what each step showed, the three answers, and the report text.

use uvc_sim::{BehaviourProfile, CommandLapse, OsdLetters, RepeatedStart};

/// What one step showed.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub title: &'static str,
    /// The lines sent (without `$`, `*hh` and line end), polls left out.
    pub sent: Vec<String>,
    pub observed: Vec<String>,
}

/// One open point's answer, or why it could not be told.
pub type Answer<T> = Result<T, String>;

/// The session's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub steps: Vec<StepReport>,
    pub command_lapse: Answer<CommandLapse>,
    pub repeated_omstart: Answer<RepeatedStart>,
    pub osd_letters: Answer<OsdLetters>,
    /// Whether the last `$OMSTOP` was acknowledged.
    pub stopped: bool,
}

impl Report {
    /// The profile the answers make, when every point was told.
    pub fn profile(&self) -> Option<BehaviourProfile> {
        Some(BehaviourProfile {
            command_lapse: *self.command_lapse.as_ref().ok()?,
            repeated_omstart: *self.repeated_omstart.as_ref().ok()?,
            osd_letters: *self.osd_letters.as_ref().ok()?,
        })
    }

    /// The report for people: each step, then each answer and the profile.
    pub fn text(&self) -> String {
        let mut t = String::from("bench check report\n");
        for (i, s) in self.steps.iter().enumerate() {
            t.push_str(&format!("step {}: {}\n", i + 1, s.title));
            for line in &s.sent {
                t.push_str(&format!("  sent ${line}\n"));
            }
            for line in &s.observed {
                t.push_str(&format!("  saw  {line}\n"));
            }
        }
        fn answer<T: Copy>(a: &Answer<T>, word: fn(T) -> &'static str) -> String {
            match a {
                Ok(v) => word(*v).to_string(),
                Err(why) => format!("undetermined ({why})"),
            }
        }
        t.push_str(&format!(
            "command timeout lapse: {}\n",
            answer(&self.command_lapse, CommandLapse::word)
        ));
        t.push_str(&format!(
            "repeated $OMSTART: {}\n",
            answer(&self.repeated_omstart, RepeatedStart::word)
        ));
        t.push_str(&format!(
            "$OSD letters: {}\n",
            answer(&self.osd_letters, OsdLetters::word)
        ));
        match self.profile() {
            Some(p) => t.push_str(&format!("profile: {}\n", p.name())),
            None => t.push_str("profile: none (a point above is undetermined)\n"),
        }
        if !self.stopped {
            t.push_str(
                "WARNING: the last $OMSTOP was never acknowledged: stop the mission on the UVC\n",
            );
        }
        t
    }
}
