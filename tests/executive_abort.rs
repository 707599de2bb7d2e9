//! The safety envelope's abort end to end: `circum run` against `circum uvc-sim` over loopback at
//! time scale 40. Leaving the operating region (an abort by default) sends `$OMSTOP` until the
//! simulated frontseat acknowledges it (`$ACK,1,0,0`); nothing is commanded after it, and the
//! simulated vehicle's mission stops (mode `S`, neutral actuators).

mod common;

use common::*;
use telemetry::read::LogMessage;

/// The region's east edge 26 m east of the origin cuts the 8 m circle about (20, 10):
/// 26 / (111320 cos 40.3378 deg) = 0.000306 deg of longitude.
const REGION_EAST_26M: &str = "region = [[40.3370, -74.6346], [40.3370, -74.633294], [40.3390, -74.633294], [40.3390, -74.6346]]";

/// The raw lines logged on `/frontseat/tx` or `/frontseat/rx`, with their log times.
fn lines(messages: &[LogMessage], topic: &str) -> Vec<(f64, String)> {
    messages_on(messages, topic)
        .into_iter()
        .filter_map(|(t, v)| Some((t, v["text"].as_str()?.to_string())))
        .collect()
}

/// The simulator's truth as (t, mode, motor) from its CSV.
fn truth_modes(path: &std::path::Path) -> Vec<(f64, String, u32)> {
    let text = std::fs::read_to_string(path).expect("truth csv");
    let mut rows = text.lines();
    let header: Vec<&str> = rows.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (ct, cm, cmo) = (col("t"), col("mode"), col("motor"));
    rows.filter_map(|l| {
        let f: Vec<&str> = l.split(',').collect();
        Some((
            f.get(ct)?.parse().ok()?,
            f.get(cm)?.to_string(),
            f.get(cmo)?.parse().ok()?,
        ))
    })
    .collect()
}

/// Leaving the region aborts: one `safety.abort` event naming the breach, `$OMSTOP,0*06` on the
/// wire until the frontseat's `$ACK,1,0,0`, the acknowledgement logged with its attempt count,
/// no `$OMP`/`$OMS` after the first `$OMSTOP`, and the simulator's vehicle stopped (mode `S`,
/// motor neutral) from then to the end. The log is whole and the run lasts its duration.
#[test]
fn leaving_the_region_stops_the_frontseat_mission_with_an_acknowledged_omstop() {
    let duration = 240.0;
    let safety = safety_table(REGION_EAST_26M, 2.0, "auto");
    // The region's edge may come before the circle does (a CI run aborted on the way in, 59 of
    // 240 periods commanded, and exited 1 as a run that never circled): either outcome is
    // checked by lab_run_with, and the abort's below hold for both.
    let run = lab_run_with(&LabSpec {
        scale: 40.0,
        duration,
        executive_extra: &safety,
        may_fall_short: true,
        ..LabSpec::default()
    });
    let m = &run.messages;
    assert_log_complete(m, &run.report, &run.stdout, &run.log, duration, 1.75);
    let aborts: Vec<(f64, telemetry::LogEvent)> = events(m)
        .into_iter()
        .filter(|(_, e)| e.name == "safety.abort")
        .collect();
    assert_eq!(aborts.len(), 2, "the abort and its outcome: {aborts:?}");
    let (abort_t, said) = &aborts[0];
    assert_eq!(said.kind, "abort", "{}", said.message);
    let region = safety_conditions(m)
        .into_iter()
        .find(|(_, c)| c.raised && c.kind == "region");
    assert!(
        region.is_some_and(|(t, _)| t == *abort_t),
        "no region breach raised with the abort at {abort_t:.2}"
    );
    let (ack_t, outcome) = &aborts[1];
    assert_eq!(outcome.kind, "stop_acknowledged", "{}", outcome.message);
    assert_eq!(outcome.number("attempts"), Some(1.0), "{}", outcome.message);
    let tx = lines(m, "/frontseat/tx");
    let stops: Vec<f64> = tx
        .iter()
        .filter(|(_, l)| l == "$OMSTOP,0*06")
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(
        stops.len(),
        1,
        "one $OMSTOP, acknowledged at once: {stops:?}"
    );
    let first_stop = stops[0];
    eprintln!(
        "abort at {abort_t:.2}, $OMSTOP +{:.3} s, acknowledged +{:.3} s",
        first_stop - abort_t,
        ack_t - first_stop
    );
    // Measured over three runs: the $OMSTOP goes out 0.006 to 0.008 mission seconds after the
    // abort and its $ACK comes 0.001 to 0.002 s later (well under 1 ms of wall time at scale
    // 40); 2 s is 50 ms of wall time, room for a loaded machine.
    assert!(
        first_stop >= *abort_t && first_stop - abort_t < 2.0,
        "$OMSTOP at {first_stop:.2}, abort at {abort_t:.2}"
    );
    assert!(
        *ack_t >= first_stop && ack_t - first_stop < 2.0,
        "acknowledged at {ack_t:.2}, sent at {first_stop:.2}"
    );
    let acked = lines(m, "/frontseat/rx")
        .iter()
        .any(|(t, l)| *t >= first_stop && l.starts_with("$ACK,1,0,0"));
    assert!(acked, "no $ACK,1,0,0 after the $OMSTOP");
    let commanded_after: Vec<&(f64, String)> = tx
        .iter()
        .filter(|(t, l)| *t >= first_stop && (l.starts_with("$OMP") || l.starts_with("$OMS,")))
        .collect();
    assert!(
        commanded_after.is_empty(),
        "commanded after the abort: {:?}",
        &commanded_after[..commanded_after.len().min(5)]
    );
    let commanded_before = tx
        .iter()
        .filter(|(t, l)| *t < first_stop && l.starts_with("$OMP"))
        .count();
    assert!(
        commanded_before > 20,
        "only {commanded_before} $OMP before the abort"
    );
    // Every /command after the abort is a stop; the controller reported its abort state.
    assert!(commands(m)
        .iter()
        .filter(|(t, _)| *t > *abort_t)
        .all(|(_, k)| k == "stop"));
    assert!(topic(m, "/control")
        .last()
        .is_some_and(|c| c["state"] == "abort"));

    // The simulator's side: stopped ("S", neutral motor) from the stop on, to the end.
    let csv = std::fs::read_dir(run.dir.path())
        .expect("run dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.to_string_lossy().ends_with("-truth.csv"))
        .expect("the simulator's truth csv");
    let truth = truth_modes(&csv);
    let stopped_from = truth
        .iter()
        .position(|(_, mode, _)| mode == "S")
        .expect("the simulated vehicle never stopped");
    let after = &truth[stopped_from..];
    assert!(
        after
            .iter()
            .all(|(_, mode, motor)| mode == "S" && *motor == 128),
        "the vehicle moved on after its stop"
    );
    let stopped_s = after.last().expect("rows").0 - after[0].0;
    assert!(
        stopped_s > 30.0,
        "stopped for only {stopped_s:.1} simulation seconds"
    );
}
