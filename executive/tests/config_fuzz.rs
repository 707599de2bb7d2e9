//! Every config value is validated before anything starts: random numbers (inf, NaN, zero,
//! negative, huge, tiny) put in the lab mission's numeric keys are refused with an error or
//! accepted, and an accepted config starts a core; nothing panics.

use executive::ExecutiveCore;
use mission::config::MissionConfig;
use proptest::prelude::*;

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

/// Keys the test sets under `[executive]` (`sub.key`: in `[executive.sub]`).
const EXECUTIVE_KEYS: &[&str] = &[
    "fix_latency_s",
    "fix_time_tolerance_s",
    "lag_compensation_s",
    "safety.fix_stale_s",
    "safety.heading_stale_s",
    "safety.peer_stale_s",
    "safety.min_standoff_m",
    "safety.max_mission_time_s",
];

/// Keys set in the vehicle's inline frontseat table (`link.key`: in its `link`).
const FRONTSEAT_KEYS: &[&str] = &[
    "connect_timeout_s",
    "write_timeout_s",
    "reconnect_initial_s",
    "reconnect_max_s",
    "silence_reconnect_s",
    "link.poll_period_s",
    "link.no_data_timeout_s",
    "link.resend_fraction",
    "link.min_command_interval_s",
    "link.omstart_ack_timeout_s",
];

fn toml_number(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v == f64::INFINITY {
        "inf".into()
    } else if v == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        format!("{v:e}")
    }
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(1e-300),
        Just(1e300),
        any::<f64>(),
        0.0..100.0f64,
    ]
}

/// Sets `key = value` in `[table]` (or `[table.sub]` for `sub.key`): replaces the key's line
/// when the table has it, else adds it at the table's end.
fn set(text: &str, table: &str, key: &str) -> impl Fn(&str) -> String {
    let (table, key) = match key.rsplit_once('.') {
        Some((sub, k)) => (format!("{table}.{sub}"), k.to_string()),
        None => (table.to_string(), key.to_string()),
    };
    let text = text.to_string();
    move |value: &str| {
        let header = format!("[{table}]");
        let mut out: Vec<String> = Vec::new();
        let mut in_table = false;
        let mut done = false;
        for line in text.lines() {
            let trimmed = line.trim_start();
            if trimmed.starts_with('[') {
                if in_table && !done {
                    out.push(format!("{key} = {value}"));
                    done = true;
                }
                in_table = trimmed == header;
            }
            let is_key = trimmed.split('=').next().map(str::trim) == Some(key.as_str());
            if in_table && !done && is_key {
                out.push(format!("{key} = {value}"));
                done = true;
                continue;
            }
            out.push(line.to_string());
        }
        if !done {
            if !in_table {
                out.push(header);
            }
            out.push(format!("{key} = {value}"));
        }
        out.join("\n")
    }
}

/// The lab's frontseat line as shipped.
const LAB_FRONTSEAT: &str =
    "frontseat = { transport = { kind = \"tcp\", address = \"127.0.0.1:5000\" }, \
     link = { remote_helm_version_major = 5, oms_heading_reference = \"magnetic\" } }";

/// The lab's frontseat line with `keys` set.
fn frontseat(text: &str, keys: &[(usize, f64)]) -> String {
    let mut top = Vec::new();
    let mut link = Vec::new();
    for &(k, v) in keys {
        let key = FRONTSEAT_KEYS[k];
        let entry = |name: &str| format!("{name} = {}", toml_number(v));
        match key.strip_prefix("link.") {
            Some(name) if !link.iter().any(|l: &String| l.starts_with(name)) => {
                link.push(entry(name))
            }
            None if !top.iter().any(|l: &String| l.starts_with(key)) => top.push(entry(key)),
            _ => {}
        }
    }
    // The two keys a link table must name, as the lab's line has them.
    link.push("remote_helm_version_major = 5".into());
    link.push("oms_heading_reference = \"magnetic\"".into());
    top.push(format!("link = {{ {} }}", link.join(", ")));
    let extra: String = top.iter().map(|e| format!(", {e}")).collect();
    let line = format!(
        "frontseat = {{ transport = {{ kind = \"tcp\", address = \"127.0.0.1:5000\" }}{extra} }}"
    );
    text.replace(LAB_FRONTSEAT, &line)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn the_loader_refuses_or_accepts_random_values_and_never_panics(
        exec_values in proptest::collection::vec((0..EXECUTIVE_KEYS.len(), value()), 0..4),
        frontseat_values in proptest::collection::vec((0..FRONTSEAT_KEYS.len(), value()), 0..4),
    ) {
        let mut text = frontseat(LAB, &frontseat_values);
        for (k, v) in exec_values {
            text = set(&text, "executive", EXECUTIVE_KEYS[k])(&toml_number(v));
        }
        let Ok(mission) = MissionConfig::from_toml_str(&text) else { return Ok(()) };
        let Ok(facts) = mission.check() else { return Ok(()) };
        let Ok(Some(exec)) = executive::ExecutiveConfig::from_mission(&mission) else {
            return Ok(());
        };
        for v in &exec.vehicles {
            if let Some(f) = &v.frontseat {
                // What the shell turns into durations: accepted values must convert.
                for s in [f.connect_timeout_s, f.write_timeout_s, f.reconnect_initial_s,
                          f.reconnect_max_s, f.link.poll_period_s, f.link.no_data_timeout_s,
                          f.link.omstart_ack_timeout_s * f64::from(f.link.omstart_attempts)] {
                    prop_assert!(std::time::Duration::try_from_secs_f64(s).is_ok(), "{s}");
                }
            }
        }
        let core = ExecutiveCore::new(&mission, &facts, &exec, 0, 1.8e9);
        prop_assert!(core.is_ok(), "accepted but the core refused: {:?}", core.err());
    }
}

#[test]
fn an_infinite_connect_timeout_is_refused_with_its_key() {
    let text = frontseat(LAB, &[(0, f64::INFINITY)]);
    assert!(text.contains("connect_timeout_s = inf"), "{text}");
    let mission = MissionConfig::from_toml_str(&text).expect("toml");
    let err = executive::ExecutiveConfig::from_mission(&mission).expect_err("inf refused");
    let msg = err.to_string();
    assert!(msg.contains("connect_timeout_s = inf"), "{msg}");
}
