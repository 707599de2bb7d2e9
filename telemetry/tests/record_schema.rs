//! The generated JSON schemas carry Foxglove's field names and shapes, and records round-trip.

use serde_json::Value;
use telemetry::*;

fn required(schema: &Value) -> Vec<String> {
    let mut names: Vec<String> = schema["required"]
        .as_array()
        .expect("required list")
        .iter()
        .map(|v| v.as_str().expect("name").to_string())
        .collect();
    names.sort();
    names
}

fn sorted(names: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    v.sort();
    v
}

fn has_type(prop: &Value, ty: &str) -> bool {
    match &prop["type"] {
        Value::String(s) => s == ty,
        Value::Array(a) => a.iter().any(|t| t == ty),
        _ => false,
    }
}

#[test]
fn location_fix_schema_matches_foxglove_fields() {
    let s = LocationFix::schema_json();
    assert_eq!(s["title"], "foxglove.LocationFix");
    assert_eq!(
        required(&s),
        sorted(&[
            "timestamp",
            "frame_id",
            "latitude",
            "longitude",
            "altitude",
            "position_covariance",
            "position_covariance_type"
        ])
    );
    let p = &s["properties"];
    assert_eq!(required(&p["timestamp"]), sorted(&["sec", "nsec"]));
    assert!(has_type(&p["timestamp"]["properties"]["sec"], "integer"));
    assert!(has_type(&p["latitude"], "number"));
    assert!(has_type(&p["frame_id"], "string"));
    assert!(has_type(&p["position_covariance"], "array"));
    assert_eq!(p["position_covariance"]["minItems"], 9);
    assert_eq!(p["position_covariance"]["maxItems"], 9);
    assert!(has_type(&p["position_covariance_type"], "integer"));
}

#[test]
fn pose_in_frame_schema_matches_foxglove_fields() {
    let s = PoseInFrame::schema_json();
    assert_eq!(s["title"], "foxglove.PoseInFrame");
    assert_eq!(required(&s), sorted(&["timestamp", "frame_id", "pose"]));
    let pose = &s["properties"]["pose"];
    assert_eq!(required(pose), sorted(&["position", "orientation"]));
    assert_eq!(
        required(&pose["properties"]["position"]),
        sorted(&["x", "y", "z"])
    );
    assert_eq!(
        required(&pose["properties"]["orientation"]),
        sorted(&["x", "y", "z", "w"])
    );
    // No $ref anywhere: simple viewers need the subschemas inline.
    assert!(!s.to_string().contains("$ref"));
}

#[test]
fn log_schema_matches_foxglove_fields() {
    let s = LogEvent::schema_json();
    assert_eq!(s["title"], "foxglove.Log");
    assert_eq!(
        required(&s),
        sorted(&["timestamp", "level", "message", "name", "file", "line"])
    );
    assert!(has_type(&s["properties"]["level"], "integer"));
    assert!(has_type(&s["properties"]["line"], "integer"));
    let e = LogEvent::new(
        3.5,
        LogLevel::Error,
        "safety",
        "region",
        "left the operating region",
    );
    assert_eq!(e.level, 4);
    assert_eq!(
        e.timestamp,
        Timestamp {
            sec: 3,
            nsec: 500_000_000
        }
    );
    assert!(e.file.ends_with("record_schema.rs"), "{}", e.file);
    // The kind and numbers are extra fields Foxglove ignores; a log from before them reads.
    let e = e.with("distance_m", 212.5);
    let json = serde_json::to_value(&e).unwrap();
    assert_eq!(json["kind"], "region");
    assert_eq!(json["numbers"]["distance_m"], 212.5);
    let mut old = json.clone();
    let fields = old.as_object_mut().unwrap();
    fields.remove("kind");
    fields.remove("numbers");
    let old: LogEvent = serde_json::from_value(old).unwrap();
    assert_eq!((old.kind.as_str(), old.numbers.len()), ("", 0));
    assert_eq!(old.message, e.message);
}

#[test]
fn pose_json_has_foxglove_shape() {
    let p = PoseInFrame::enu(1.0, 3.0, -4.0, std::f64::consts::FRAC_PI_2);
    let v = serde_json::to_value(&p).unwrap();
    assert_eq!(v["frame_id"], "enu");
    assert_eq!(v["pose"]["position"]["x"], 3.0);
    assert_eq!(v["pose"]["position"]["y"], -4.0);
    let w = v["pose"]["orientation"]["w"].as_f64().unwrap();
    let z = v["pose"]["orientation"]["z"].as_f64().unwrap();
    assert!((w - 0.5f64.sqrt()).abs() < 1e-12 && (z - 0.5f64.sqrt()).abs() < 1e-12);
}

#[test]
fn direction_picks_topic_and_decode_round_trips() {
    let rx = FrontseatSentence {
        direction: Direction::Rx,
        text: "$OSI,8080*00".into(),
    };
    let tx = FrontseatSentence {
        direction: Direction::Tx,
        text: "$OMP,1*00".into(),
    };
    assert_eq!(rx.topic(), "/frontseat/rx");
    assert_eq!(tx.topic(), "/frontseat/tx");
    let json = serde_json::to_vec(&tx).unwrap();
    assert_eq!(
        String::from_utf8(json.clone()).unwrap(),
        r#"{"direction":"tx","text":"$OMP,1*00"}"#
    );
    assert_eq!(
        Telemetry::decode("/frontseat/tx", &json).unwrap(),
        Telemetry::FrontseatSentence(tx)
    );
    assert!(matches!(
        Telemetry::decode("/nope", b"{}"),
        Err(DecodeError::UnknownTopic { .. })
    ));
    assert!(matches!(
        Telemetry::decode("/control", b"{\"t\":1}"),
        Err(DecodeError::Json {
            schema: "circum.ControlState",
            ..
        })
    ));
}

#[test]
fn every_schema_is_an_object_schema_with_its_title() {
    fn check<R: Record>() {
        let s = R::schema_json();
        assert_eq!(s["title"], R::SCHEMA_NAME);
        assert_eq!(s["type"], "object", "{}", R::SCHEMA_NAME);
    }
    check::<FrontseatSentence>();
    check::<EnuFix>();
    check::<CompassHeading>();
    check::<MotionEstimate>();
    check::<ControlState>();
    check::<Command>();
    check::<PeerReport>();
    check::<TargetSet>();
    check::<LinkState>();
    check::<LinkCounters>();
    check::<Condition>();
    check::<FrontseatState>();
    check::<Truth>();
    check::<ReceiverLine>();
    check::<TagDetection>();
    check::<TrackerState>();
    check::<AnimalTruth>();
    // 18 topics, and the tracking six: /receiver/rx, /tag/detections, /tracker/estimate,
    // /tracker/state, /tracker/particles, /animal/truth.
    assert_eq!(topic_table().len(), 24);
}

#[test]
fn states_and_guards_keep_the_names_old_logs_carry() {
    let old = br#"{"t":1.0,"state":"circumnavigate","target_index":0,"rho":null,"beta":null,
        "gamma":null,"e":null,"guard":"CosBeta","v":0.5,"omega":0.0,"order_index":1,
        "compute_us":1.0}"#;
    let c: ControlState = serde_json::from_slice(old).unwrap();
    assert_eq!(c.state, MissionState::Circumnavigate);
    assert_eq!(c.guard, Some(Guard::CosBeta));
    let json = serde_json::to_value(&c).unwrap();
    assert_eq!(json["state"], "circumnavigate");
    assert_eq!(json["guard"], "CosBeta");
    for (state, name) in [
        (MissionState::Transit, "transit"),
        (MissionState::Wait, "wait"),
        (MissionState::Hold, "hold"),
        (MissionState::Abort, "abort"),
    ] {
        assert_eq!(serde_json::to_value(state).unwrap(), name);
    }
    assert_eq!(serde_json::to_value(Guard::Standoff).unwrap(), "Standoff");
    // The generated schema names every state, so a viewer can check the field.
    let s = ControlState::schema_json();
    let state = s["properties"]["state"].to_string();
    for name in ["transit", "wait", "circumnavigate", "hold", "abort"] {
        assert!(state.contains(&format!("\"{name}\"")), "{state}");
    }
}

/// A peer report's vehicle id is a number; logs from before hold its text, and read the same.
#[test]
fn a_peer_reports_id_reads_as_a_number_or_its_text_and_nothing_else() {
    let report = telemetry::testing::peer(4.0, 2, 1.0, -1.0, 0);
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["id"], 2);
    let mut old = json.clone();
    old["id"] = "2".into();
    let old: PeerReport = serde_json::from_value(old).unwrap();
    assert_eq!(old, report);
    for bad in [
        serde_json::json!("two"),
        serde_json::json!(-1),
        serde_json::json!(5e9),
    ] {
        let mut wrong = json.clone();
        wrong["id"] = bad.clone();
        let err = serde_json::from_value::<PeerReport>(wrong).unwrap_err();
        assert!(err.to_string().contains("a vehicle id"), "{bad}: {err}");
    }
}
