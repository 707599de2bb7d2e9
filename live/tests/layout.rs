//! The shipped Foxglove layout (`foxglove/circum.json`): every panel it places is configured,
//! every topic it names is one the live view publishes, under the names the server gives them,
//! and every log (each vehicle's `/auvN/events`, the station's `/events`) has a panel.

use std::collections::BTreeSet;
use std::path::PathBuf;

use live::server::TOPIC_LOCATION;
use live::vehicle_topic;
use serde_json::Value;
use telemetry::live::{TOPIC_SCENE, TOPIC_STATUS};
use telemetry::{TOPIC_CONTROL, TOPIC_EVENTS};

fn layout() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../foxglove/circum.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Panel ids in a mosaic tree (a string leaf or a {first, second} split).
fn leaves(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(id) => out.push(id.clone()),
        Value::Object(split) => {
            leaves(&split["first"], out);
            leaves(&split["second"], out);
        }
        other => panic!("not a layout node: {other}"),
    }
}

fn strings(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) => out.push(s.clone()),
        Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
        Value::Object(o) => o.values().for_each(|x| strings(x, out)),
        _ => {}
    }
}

#[test]
fn every_placed_panel_is_configured_and_every_topic_is_published() {
    let layout = layout();
    let configs = layout["configById"].as_object().unwrap();
    let mut placed = Vec::new();
    leaves(&layout["layout"], &mut placed);
    for id in placed.clone() {
        assert!(
            configs.contains_key(&id),
            "{id} is placed but not configured"
        );
        if id.starts_with("Tab!") {
            for tab in configs[&id]["tabs"].as_array().unwrap() {
                leaves(&tab["layout"], &mut placed);
            }
        }
    }
    for id in &placed {
        assert!(
            configs.contains_key(id),
            "{id} is in a tab but not configured"
        );
    }
    let kinds: BTreeSet<&str> = placed
        .iter()
        .map(|id| id.split('!').next().unwrap())
        .collect();
    for kind in ["3D", "map", "Plot", "Table", "RosOut"] {
        assert!(kinds.contains(kind), "no {kind} panel: {kinds:?}");
    }

    // The station's own records (its silence warnings) have no vehicle: the bare topic.
    let mut published: BTreeSet<String> =
        BTreeSet::from([TOPIC_SCENE.to_string(), TOPIC_EVENTS.to_string()]);
    for v in 0..3 {
        for t in [TOPIC_STATUS, TOPIC_LOCATION, TOPIC_CONTROL, TOPIC_EVENTS] {
            published.insert(vehicle_topic(v, t));
        }
    }
    let mut named = Vec::new();
    strings(&layout["configById"], &mut named);
    let topics: Vec<&String> = named.iter().filter(|s| s.starts_with('/')).collect();
    assert!(topics.len() > 10, "{topics:?}");
    for s in topics {
        // A message path: the topic, then `.field`.
        let topic = s.split('.').next().unwrap();
        assert!(
            published.contains(topic),
            "{s} names a topic the live view does not publish"
        );
    }
    // Each vehicle's log and the station's have a panel.
    for topic in (0..3)
        .map(|v| vehicle_topic(v, TOPIC_EVENTS))
        .chain([TOPIC_EVENTS.to_string()])
    {
        assert!(named.contains(&topic), "no panel shows {topic}");
    }
    // The plots read fields ControlState has.
    for field in ["rho", "beta", "e"] {
        assert!(named
            .iter()
            .any(|s| s.ends_with(&format!("/control.{field}"))));
    }
}
