//! Any one record: [`Telemetry`], decoded by the topic it was logged on.

use super::*;

/// Any one record, decoded by its topic.
#[derive(Debug, Clone, PartialEq)]
pub enum Telemetry {
    FrontseatSentence(FrontseatSentence),
    LocationFix(LocationFix),
    EnuFix(EnuFix),
    CompassHeading(CompassHeading),
    PoseInFrame(PoseInFrame),
    MotionEstimate(MotionEstimate),
    ControlState(ControlState),
    Command(Command),
    PeerReport(PeerReport),
    TargetSet(TargetSet),
    LinkState(LinkState),
    LinkCounters(LinkCounters),
    LogEvent(LogEvent),
    Condition(Condition),
    FrontseatState(FrontseatState),
    Truth(Truth),
    ReceiverLine(ReceiverLine),
    TagDetection(TagDetection),
    TrackerEstimate(TrackerEstimate),
    TrackerState(TrackerState),
    PointCloud(PointCloud),
    AnimalTruth(AnimalTruth),
}

/// Why a message could not be decoded into a [`Telemetry`] record.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("topic {topic:?} is not one of circum's telemetry topics")]
    UnknownTopic { topic: String },
    #[error("message on {topic} is not a valid {schema}: {source}")]
    Json {
        topic: String,
        schema: &'static str,
        source: serde_json::Error,
    },
}

fn decode_as<R: Record>(topic: &str, json: &[u8]) -> Result<R, DecodeError> {
    serde_json::from_slice(json).map_err(|source| DecodeError::Json {
        topic: topic.into(),
        schema: R::SCHEMA_NAME,
        source,
    })
}

impl Telemetry {
    /// Decode a JSON message by the topic it was logged on.
    pub fn decode(topic: &str, json: &[u8]) -> Result<Telemetry, DecodeError> {
        use Telemetry as T;
        Ok(match topic {
            TOPIC_FRONTSEAT_RX | TOPIC_FRONTSEAT_TX => {
                T::FrontseatSentence(decode_as(topic, json)?)
            }
            TOPIC_GPS_FIX => T::LocationFix(decode_as(topic, json)?),
            TOPIC_GPS_ENU => T::EnuFix(decode_as(topic, json)?),
            TOPIC_COMPASS => T::CompassHeading(decode_as(topic, json)?),
            TOPIC_ESTIMATE_POSE => T::PoseInFrame(decode_as(topic, json)?),
            TOPIC_ESTIMATE_MOTION => T::MotionEstimate(decode_as(topic, json)?),
            TOPIC_CONTROL => T::ControlState(decode_as(topic, json)?),
            TOPIC_COMMAND => T::Command(decode_as(topic, json)?),
            TOPIC_FLEET_RX | TOPIC_FLEET_TX => T::PeerReport(decode_as(topic, json)?),
            TOPIC_TARGETS => T::TargetSet(decode_as(topic, json)?),
            TOPIC_LINK_STATE => T::LinkState(decode_as(topic, json)?),
            TOPIC_LINK_COUNTERS => T::LinkCounters(decode_as(topic, json)?),
            TOPIC_EVENTS => T::LogEvent(decode_as(topic, json)?),
            TOPIC_CONDITIONS => T::Condition(decode_as(topic, json)?),
            TOPIC_FRONTSEAT_STATUS => T::FrontseatState(decode_as(topic, json)?),
            TOPIC_TRUTH => T::Truth(decode_as(topic, json)?),
            TOPIC_RECEIVER_RX => T::ReceiverLine(decode_as(topic, json)?),
            TOPIC_TAG_DETECTIONS => T::TagDetection(decode_as(topic, json)?),
            TOPIC_TRACKER_ESTIMATE => T::TrackerEstimate(decode_as(topic, json)?),
            TOPIC_TRACKER_STATE => T::TrackerState(decode_as(topic, json)?),
            TOPIC_TRACKER_PARTICLES => T::PointCloud(decode_as(topic, json)?),
            TOPIC_ANIMAL_TRUTH => T::AnimalTruth(decode_as(topic, json)?),
            _ => {
                return Err(DecodeError::UnknownTopic {
                    topic: topic.into(),
                })
            }
        })
    }

    /// The topic this record is logged on.
    pub fn topic(&self) -> &'static str {
        match self {
            Telemetry::FrontseatSentence(r) => r.topic(),
            Telemetry::LocationFix(r) => r.topic(),
            Telemetry::EnuFix(r) => r.topic(),
            Telemetry::CompassHeading(r) => r.topic(),
            Telemetry::PoseInFrame(r) => r.topic(),
            Telemetry::MotionEstimate(r) => r.topic(),
            Telemetry::ControlState(r) => r.topic(),
            Telemetry::Command(r) => r.topic(),
            Telemetry::PeerReport(r) => r.topic(),
            Telemetry::TargetSet(r) => r.topic(),
            Telemetry::LinkState(r) => r.topic(),
            Telemetry::LinkCounters(r) => r.topic(),
            Telemetry::LogEvent(r) => r.topic(),
            Telemetry::Condition(r) => r.topic(),
            Telemetry::FrontseatState(r) => r.topic(),
            Telemetry::Truth(r) => r.topic(),
            Telemetry::ReceiverLine(r) => r.topic(),
            Telemetry::TagDetection(r) => r.topic(),
            Telemetry::TrackerEstimate(r) => r.topic(),
            Telemetry::TrackerState(r) => r.topic(),
            Telemetry::PointCloud(r) => r.topic(),
            Telemetry::AnimalTruth(r) => r.topic(),
        }
    }
}

/// (topic, schema name) of every record type, for documentation and checks.
pub fn topic_table() -> Vec<(&'static str, &'static str)> {
    fn rows<R: Record>(out: &mut Vec<(&'static str, &'static str)>) {
        out.extend(R::TOPICS.iter().map(|t| (*t, R::SCHEMA_NAME)));
    }
    let mut out = Vec::new();
    rows::<FrontseatSentence>(&mut out);
    rows::<LocationFix>(&mut out);
    rows::<EnuFix>(&mut out);
    rows::<CompassHeading>(&mut out);
    rows::<PoseInFrame>(&mut out);
    rows::<MotionEstimate>(&mut out);
    rows::<ControlState>(&mut out);
    rows::<Command>(&mut out);
    rows::<PeerReport>(&mut out);
    rows::<TargetSet>(&mut out);
    rows::<LinkState>(&mut out);
    rows::<LinkCounters>(&mut out);
    rows::<LogEvent>(&mut out);
    rows::<Condition>(&mut out);
    rows::<FrontseatState>(&mut out);
    rows::<Truth>(&mut out);
    rows::<ReceiverLine>(&mut out);
    rows::<TagDetection>(&mut out);
    rows::<TrackerEstimate>(&mut out);
    rows::<TrackerState>(&mut out);
    rows::<PointCloud>(&mut out);
    rows::<AnimalTruth>(&mut out);
    out
}
