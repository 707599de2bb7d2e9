//! `/scene`, `/auvN/status` and `/auvN/location`, and the logged records that carry a Foxglove
//! schema name, validate against Foxglove's published JSON schemas (vendored as test fixtures in
//! `tests/fixtures/foxglove/`, with their licence and upstream commit; used for validation only)
//! and against the schemas the project generates; and the generated scene schema has Foxglove's
//! fields, no more, no fewer.

use std::collections::BTreeSet;
use std::path::PathBuf;

use live::scene::{build_scene, Parts, SceneConfig};
use live::status::{status_row, LinkSource};
use live::view::FleetView;
use serde_json::Value;
use telemetry::live::{SceneUpdate, VehicleStatus};
use telemetry::{
    Condition, ControlState, LocationFix, LogEvent, LogLevel, PoseInFrame, Record, TargetPoint,
    TargetSet, Telemetry,
};

fn foxglove_schema(name: &str) -> Value {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/foxglove");
    let path = dir.join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (see tests/fixtures/foxglove/README.md)",
            path.display()
        )
    });
    serde_json::from_str(&text).unwrap()
}

fn assert_valid(schema: &Value, instance: &Value, what: &str) {
    let validator = jsonschema::validator_for(schema).unwrap();
    let errors: Vec<String> = validator
        .iter_errors(instance)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "{what}: {errors:#?}");
}

fn view() -> FleetView {
    let mut view = FleetView::new(10, 1.0);
    view.ingest(
        1,
        0.0,
        &Telemetry::TargetSet(TargetSet::new(
            0.0,
            telemetry::TargetOrigin::Config,
            (0..20).map(|i| TargetPoint {
                x: f64::from(i) * 0.1,
                y: -f64::from(i) * 0.05,
                theta: 0.0,
                v: 0.0,
                omega: 0.0,
            }),
        )),
    );
    for (id, x) in [(0, -10.0), (1, 8.0), (2, 3.0)] {
        for k in 0..5 {
            let t = f64::from(k);
            view.ingest(
                id,
                t,
                &Telemetry::PoseInFrame(PoseInFrame::enu(t, x + t, 2.0 * t, 0.4 * t)),
            );
        }
    }
    view.ingest(
        1,
        5.0,
        &Telemetry::ControlState(ControlState {
            t: 5.0,
            state: telemetry::MissionState::Circumnavigate,
            target_index: Some(3),
            rho: Some(0.3),
            beta: Some(0.02),
            gamma: Some(1.0),
            e: None,
            e_next: None,
            cluster: Some(0),
            guard: None,
            v: 0.5,
            omega: 0.06,
            order_index: Some(1),
            compute_us: 9.0,
        }),
    );
    view.ingest(
        1,
        5.0,
        &Telemetry::PointCloud(telemetry::PointCloud::from_xy(
            5.0,
            "enu",
            (0..50).map(|i| [f64::from(i) * 0.3, 1.0 - f64::from(i) * 0.1]),
        )),
    );
    view.ingest(
        1,
        5.0,
        &Telemetry::Condition(Condition {
            t: 5.0,
            source: "safety".into(),
            kind: "region".into(),
            raised: true,
            numbers: Default::default(),
            text: "outside the operating region".into(),
        }),
    );
    view
}

fn scene() -> SceneUpdate {
    let config = SceneConfig {
        radius: 8.0,
        radii: Default::default(),
        region: vec![[-60.0, -60.0], [60.0, -60.0], [60.0, 60.0], [-60.0, 60.0]],
    };
    build_scene(&view(), &config, Parts::ALL)
}

#[test]
fn the_scene_validates_against_foxglove_scene_update() {
    let scene = scene();
    // Every primitive kind the builder makes is in this one.
    let kinds: BTreeSet<&str> = scene
        .entities
        .iter()
        .flat_map(|e| {
            [
                (!e.arrows.is_empty()).then_some("arrows"),
                (!e.lines.is_empty()).then_some("lines"),
                (!e.spheres.is_empty()).then_some("spheres"),
                (!e.texts.is_empty()).then_some("texts"),
            ]
        })
        .flatten()
        .collect();
    assert_eq!(kinds.len(), 4, "{kinds:?}");
    assert!(scene.entities.iter().any(|e| e.id == "particles/1"));
    let json = serde_json::to_value(&scene).unwrap();
    assert_valid(&foxglove_schema("SceneUpdate"), &json, "/scene vs Foxglove");
    assert_valid(&SceneUpdate::schema_json(), &json, "/scene vs generated");
}

/// The property names of every object in `ours`, path by path, must be Foxglove's.
fn same_fields(ours: &Value, theirs: &Value, path: &str, differences: &mut Vec<String>) {
    if let (Some(a), Some(b)) = (ours.get("properties"), theirs.get("properties")) {
        let (a, b) = (a.as_object().unwrap(), b.as_object().unwrap());
        let ka: BTreeSet<&String> = a.keys().collect();
        let kb: BTreeSet<&String> = b.keys().collect();
        if ka != kb {
            differences.push(format!("{path}: ours {ka:?}, Foxglove's {kb:?}"));
        }
        for k in ka.intersection(&kb) {
            same_fields(&a[*k], &b[*k], &format!("{path}.{k}"), differences);
        }
    }
    if let (Some(a), Some(b)) = (ours.get("items"), theirs.get("items")) {
        same_fields(a, b, &format!("{path}[]"), differences);
    }
}

#[test]
fn the_generated_scene_schema_has_exactly_foxglove_fields() {
    let mut differences = Vec::new();
    same_fields(
        &SceneUpdate::schema_json(),
        &foxglove_schema("SceneUpdate"),
        "SceneUpdate",
        &mut differences,
    );
    assert!(differences.is_empty(), "{differences:#?}");
    assert_eq!(SceneUpdate::schema_json()["title"], "foxglove.SceneUpdate");
}

#[test]
fn the_status_row_validates_and_its_time_is_foxglove_time() {
    let row = status_row(&view(), 1, 6.0, LinkSource::Frontseat);
    assert_eq!(row.safety, vec!["outside the operating region".to_string()]);
    let json = serde_json::to_value(&row).unwrap();
    assert_valid(&VehicleStatus::schema_json(), &json, "/status vs generated");
    // No Foxglove schema is a status row; its time field is Foxglove's `time`.
    let time = &foxglove_schema("LocationFix")["properties"]["timestamp"];
    assert_valid(
        time,
        &json["timestamp"],
        "/status timestamp vs Foxglove time",
    );
    // And the row as a whole is a table of its fields: no nested objects but the time.
    for (key, value) in json.as_object().unwrap() {
        assert!(
            key == "timestamp" || !value.is_object(),
            "{key} is an object: the table panel would fold it"
        );
    }
}

#[test]
fn the_map_fix_validates_against_foxglove_location_fix() {
    let v = &view().vehicles[&1];
    let pose = v.pose.unwrap();
    let frame = estimation::geodesy::LocalFrame::new(estimation::geodesy::Geodetic::new(
        40.3378, -74.6336, 0.0,
    ))
    .unwrap();
    let geo = frame.to_geodetic(&estimation::geodesy::Enu::new(pose.x, pose.y, 0.0));
    let fix = LocationFix::new(pose.t, geo.lat_deg, geo.lon_deg, 0.0);
    let json = serde_json::to_value(&fix).unwrap();
    assert_valid(
        &foxglove_schema("LocationFix"),
        &json,
        "/location vs Foxglove",
    );
}

/// Every logged record that takes a Foxglove schema name validates against that schema as
/// Foxglove publishes it, as the log writes it (a fix, an ENU pose, an event, the tracker's
/// estimate and its particle cloud).
#[test]
fn the_logged_records_with_foxglove_names_validate_against_foxglove() {
    fn check<R: Record + serde::Serialize>(record: &R, schema: &str) {
        assert_eq!(R::SCHEMA_NAME, format!("foxglove.{schema}"));
        let json = serde_json::to_value(record).unwrap();
        let what = format!("{} vs Foxglove's", R::SCHEMA_NAME);
        assert_valid(&foxglove_schema(schema), &json, &what);
        assert_valid(&R::schema_json(), &json, &format!("{what} generated"));
    }
    let fix = LocationFix::new(12.5, 40.3378, -74.6336, 0.0);
    check(&fix, "LocationFix");
    check(&telemetry::TrackerEstimate(fix), "LocationFix");
    check(&PoseInFrame::enu(12.5, -3.0, 4.0, 0.7), "PoseInFrame");
    check(
        &LogEvent::new(12.5, LogLevel::Warning, "safety", "fix_stale", "fix stale"),
        "Log",
    );
    let cloud = telemetry::PointCloud::from_xy(12.5, "enu", (0..30).map(|i| [f64::from(i), -0.5]));
    check(&cloud, "PointCloud");
}
