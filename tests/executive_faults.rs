//! Faults end to end: `circum run` against `circum uvc-sim --fault ...` over loopback at time
//! scale 40, one test per fault, judged by the executive's MCAP log (read with `telemetry::read`)
//! and by the simulator's ground truth. Fault windows are simulation seconds; `sim_offset` turns
//! them into the log's mission time (from the simulator clock each `$OSI` carries).

mod common;

use std::time::Duration;

use common::*;
use estimation::heading::wrap_pi;
use telemetry::read::LogMessage;
use telemetry::LogEvent;

const SCALE: f64 = 40.0;
/// A period runs on each `$OSI` answer (1 s) or, with none, after 1.5 to 1.75 s.
const PERIOD_S: f64 = 1.75;
/// Longest allowed gap between `/control` records outside a fault that silences the executive:
/// periods come at most 1.75 s apart; runs measured 1.04 to 2.03 s, once 2.76 s (a 69 ms wall
/// stall at scale 40 on the shared 2-core machine); 3.5 s is 87 ms of wall time. Lost records are
/// caught by the counts instead (`assert_log_complete`).
const MAX_GAP_S: f64 = 3.5;
/// The lab target and radius.
const TARGET: (f64, f64) = (20.0, 10.0);
const R_DES: f64 = 8.0;

fn safety() -> String {
    safety_table(REGION_ALL, 2.0, "auto")
}

/// Fix and heading staleness limit for the tests of something else (the target jump, the silent
/// peer), in mission s: 8 s is 200 ms of wall time at 40x. One CI-like run of the whole suite
/// (six of these tests' processes on 2 cores) had a 4.1 s fix gap, a 100 ms stall, trip the 4 s
/// limit 146 s after the jump; alone and in the file's own run, gaps stayed under 3.2 s.
const OTHER_TESTS_STALE_S: f64 = 8.0;

fn safety_for_other_tests() -> String {
    safety_table_stale_after(REGION_ALL, 2.0, "auto", OTHER_TESTS_STALE_S)
}

/// One executive with the safety envelope (resume "auto") against one vehicle with `faults`.
fn fault_run(duration: f64, faults: &[&str], target_extra: &str) -> LabRun {
    let safety = safety();
    lab_run_with(&LabSpec {
        scale: SCALE,
        duration,
        executive_extra: &safety,
        faults,
        target_extra,
        ..LabSpec::default()
    })
}

/// When commanding first started (the envelope armed).
fn armed_at(messages: &[LogMessage]) -> f64 {
    commands(messages)
        .iter()
        .find(|(_, k)| k == "omp")
        .expect("never commanded")
        .0
}

/// Safety breaches raised in [from, to] (log time).
fn breaches_between(messages: &[LogMessage], from: f64, to: f64) -> Vec<(f64, String)> {
    safety_conditions(messages)
        .into_iter()
        .filter(|(t, c)| *t >= from && *t <= to && c.raised)
        .map(|(t, c)| (t, c.kind))
        .collect()
}

/// The command kinds logged in [from, to] that are not `kind`.
fn commands_not(messages: &[LogMessage], kind: &str, from: f64, to: f64) -> Vec<(f64, String)> {
    commands(messages)
        .into_iter()
        .filter(|(t, k)| *t >= from && *t <= to && k != kind)
        .collect()
}

/// `/events` of part `name` in [from, to] of `kind` (any kind when empty).
fn events_like(
    messages: &[LogMessage],
    name: &str,
    kind: &str,
    from: f64,
    to: f64,
) -> Vec<(f64, LogEvent)> {
    events(messages)
        .into_iter()
        .filter(|(t, e)| *t >= from && *t <= to && e.name == name)
        .filter(|(_, e)| kind.is_empty() || e.kind == kind)
        .collect()
}

/// The first `/command` of `kind` at or after `t`.
fn first_command_after(messages: &[LogMessage], kind: &str, t: f64) -> Option<f64> {
    commands(messages)
        .into_iter()
        .find(|(ct, k)| *ct >= t && k == kind)
        .map(|c| c.0)
}

/// The numbers a stale breach of `kind` was logged with (its `/conditions` record's `age_s`
/// and `limit_s`), when raised at `raised` and when cleared at `cleared`: (age raised, age
/// cleared, limit).
fn stale_numbers(
    messages: &[LogMessage],
    kind: &str,
    raised: f64,
    cleared: f64,
) -> (f64, f64, f64) {
    let all = safety_conditions(messages);
    let numbers = |up: bool, at: f64| {
        let (_, c) = all
            .iter()
            .find(|(t, c)| *t == at && c.kind == kind && c.raised == up)
            .unwrap_or_else(|| panic!("no {kind:?} condition (raised {up}) at {at}: {all:?}"));
        (c.numbers["age_s"], c.numbers["limit_s"])
    };
    let (age_raised, limit) = numbers(true, raised);
    let (age_cleared, limit_cleared) = numbers(false, cleared);
    assert_eq!(limit, limit_cleared);
    (age_raised, age_cleared, limit)
}

/// Mean true |rho| about `center` over the last `window_s` simulation seconds commanded.
fn final_rho(run: &LabRun, center: (f64, f64), window_s: f64) -> f64 {
    let rows = commanded_rows(&run.truth, 5.0);
    let end = rows.last().expect("commanded rows").t;
    let rho = true_rho(&rows, center, R_DES, end - window_s, end + 1.0);
    assert!(rho.len() > 100, "only {} truth rows", rho.len());
    mean_sd(&rho).0
}

/// The link dropped for 20 s (TCP closed, reconnects refused): the executive logs the
/// disconnect, stops commanding while the link is down, reconnects and resumes, and its log is
/// whole.
#[test]
fn dropped_connection_stops_commanding_and_resumes_after_reconnect() {
    let duration = 300.0;
    let run = fault_run(
        duration,
        &[r#"{kind = "drop_connection", at_s = 150.0, duration_s = 20.0}"#],
        "",
    );
    let m = &run.messages;
    let end = assert_log_complete(m, &run.report, &run.stdout, &run.log, duration, PERIOD_S);
    let off = sim_offset(m);
    let (down, up) = (150.0 + off, 170.0 + off);
    let disconnected = events_like(m, "frontseat.link", "disconnected", down - 1.0, up)
        .first()
        .cloned()
        .expect("no disconnect logged");
    let connected = events_like(m, "frontseat.link", "connected", up, end)
        .first()
        .cloned()
        .expect("no reconnect logged");
    let (raised, cleared) = breach_window_after(m, "frontseat_link", down - 1.0);
    let cleared = cleared.expect("link-down breach never cleared");
    // While the link is down the simulator accepts each reconnect and closes it at once: the
    // breach must hold through those (raised once, cleared once), and the client backs off from
    // them as from refused connects (0.5, 1, 2, 4, 8, then every 10 s).
    let reconnects = events_like(m, "frontseat.link", "connected", down, up - 0.5).len();
    let link_events: Vec<(f64, bool)> = safety_conditions(m)
        .into_iter()
        .filter(|(t, c)| *t >= down - 1.0 && *t <= end && c.kind == "frontseat_link")
        .map(|(t, c)| (t, c.raised))
        .collect();
    let commanded = commands_not(m, "stop", raised, cleared - 0.01);
    let resumed = first_command_after(m, "omp", cleared).expect("never resumed");
    let (gap, gap_at) = longest_gap(&control_times(m), armed_at(m), end);
    // The simulated vehicle: the last command times out (5 s) and the frontseat idles the motor.
    let driven = run
        .truth
        .iter()
        .filter(|r| r.t >= raised - off + 6.0 && r.t < 170.0)
        .filter(|r| r.motor != 128)
        .count();
    let rho = final_rho(&run, TARGET, 60.0);
    eprintln!(
        "drop: down {down:.1}..{up:.1}; disconnected {:.1}, link-down breach {raised:.1}..{cleared:.1} \
         ({} events), {reconnects} reconnects refused, connected {:.1}, resumed {resumed:.1}; \
         driven truth rows while down {driven}; longest /control gap {gap:.2} s at {gap_at:.1}; \
         final true |rho| {rho:.3} m",
        disconnected.0,
        link_events.len(),
        connected.0
    );
    assert!(
        raised - disconnected.0 < PERIOD_S,
        "breach raised at {raised:.1}, disconnected at {:.1}",
        disconnected.0
    );
    assert!(
        (4..=8).contains(&reconnects),
        "{reconnects} reconnects in 20 s: expected a backoff of 0.5 s doubling to 10 s"
    );
    assert_eq!(link_events.len(), 2, "flapping: {link_events:?}");
    assert!(
        commanded.is_empty(),
        "commanded while the link was down: {commanded:?}"
    );
    // Back within the longest reconnect delay (10 s) and a period of the link's return
    // (measured 6.5-7.5 s: the attempt after 8 s of backoff).
    assert!(
        cleared >= up && cleared < up + 10.0 + PERIOD_S + 0.5,
        "cleared at {cleared:.1}"
    );
    assert!(resumed - cleared < 0.1, "resumed at {resumed:.1}");
    assert_eq!(
        driven, 0,
        "the vehicle was still driven while the link was down"
    );
    assert!(gap < MAX_GAP_S, "/control gap {gap:.2} s at {gap_at:.1}");
    assert!(rho < 1.0, "final true |rho| {rho:.2} m");
}

/// Garbage before every burst for 80 s (from 130 s, once the vehicle has settled on its circle)
/// must not stop the commanding: every sentence still decodes, and each burst is logged raw and
/// counted as a garbage decode error. 25 s of bad checksums make every datum stale, stop the
/// commanding, and it resumes after.
#[test]
fn garbage_is_counted_and_ignored_and_bad_checksums_stop_commanding_until_they_end() {
    let duration = 360.0;
    let run = fault_run(
        duration,
        &[
            r#"{kind = "garbage", start_s = 130.0, end_s = 210.0, bytes = 24}"#,
            r#"{kind = "bad_checksum", start_s = 250.0, end_s = 275.0}"#,
        ],
        "",
    );
    let m = &run.messages;
    let end = assert_log_complete(m, &run.report, &run.stdout, &run.log, duration, PERIOD_S);
    let off = sim_offset(m);

    // Garbage: one decode error per burst, all of class garbage, none of them lost a sentence.
    let (g0, g1) = (130.0 + off, 210.0 + off);
    let decode = events_like(m, "frontseat.decode", "", g0, g1);
    let garbage = decode.iter().filter(|(_, e)| e.kind == "garbage").count();
    let raw_garbage = m
        .iter()
        .filter(|x| &*x.topic == "/frontseat/rx" && x.log_time_s() >= g0 && x.log_time_s() <= g1)
        .filter_map(|x| x.decode::<serde_json::Value>().ok())
        .filter(|v| !v["text"].as_str().unwrap_or("").starts_with('$'))
        .count();
    let fixes = topic(m, "/gps/enu")
        .iter()
        .filter(|f| f["accepted"] == true)
        .filter(|f| f["t"].as_f64().is_some_and(|t| t >= g0 && t <= g1 - 2.0))
        .count();
    let breaches = breaches_between(m, g0, g1 + 2.0);
    let stops = commands_not(m, "omp", g0, g1);
    let truth_rho = true_rho(&run.truth, TARGET, R_DES, 130.0, 210.0);
    let max_rho = truth_rho.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "garbage: {} decode errors ({garbage} garbage, {raw_garbage} raw non-$ lines), {fixes} fixes \
         accepted, breaches {breaches:?}, non-omp commands {}; true |rho| max {max_rho:.2} m",
        decode.len(),
        stops.len()
    );
    assert_eq!(garbage, decode.len(), "other decode errors: {decode:?}");
    assert_eq!(
        garbage, raw_garbage,
        "a garbage burst not both logged and counted"
    );
    // One burst per answer: at least the 80 polls of the window, each with its own garbage.
    assert!(garbage >= 76, "only {garbage} garbage bursts in 80 s");
    // Fixes at 1 Hz keep coming (the window less the 1 s fix latency and a period).
    assert!(fixes >= 74, "only {fixes} fixes in 80 s of garbage");
    assert!(breaches.is_empty(), "breach under garbage: {breaches:?}");
    assert!(stops.is_empty(), "stopped under garbage: {stops:?}");
    assert!(
        max_rho < 1.0,
        "true |rho| reached {max_rho:.2} m under garbage"
    );

    // Bad checksums: nothing decodes, so fix and heading go stale (4 s) and the link raises no
    // data (10 s); commanding stops until good sentences come back.
    let (b0, b1) = (250.0 + off, 275.0 + off);
    let bad = events_like(m, "frontseat.decode", "bad_checksum", b0, b1).len();
    // Inside the window (less half a second at each edge for the clock offset's error) every
    // line received failed to decode.
    let rx_inside = m
        .iter()
        .filter(|x| &*x.topic == "/frontseat/rx")
        .filter(|x| x.log_time_s() > b0 + 0.5 && x.log_time_s() < b1 - 0.5)
        .count();
    let bad_inside = events_like(m, "frontseat.decode", "bad_checksum", b0 + 0.5, b1 - 0.5).len();
    let (fix_raised, fix_cleared) = breach_window_after(m, "fix", b0);
    let (hdg_raised, hdg_cleared) = breach_window_after(m, "heading", b0);
    let (data_raised, data_cleared) = breach_window_after(m, "frontseat_data", b0);
    let commanded = commands_not(m, "stop", fix_raised, b1);
    let resumed = first_command_after(m, "omp", b1).expect("never resumed");
    let (gap, gap_at) = longest_gap(&control_times(m), armed_at(m), end);
    let rho = final_rho(&run, TARGET, 60.0);
    eprintln!(
        "bad checksum {b0:.1}..{b1:.1}: {bad} bad-checksum errors ({bad_inside} of {rx_inside} lines \
         inside); fix stale {fix_raised:.1}..{fix_cleared:?}, \
         heading stale {hdg_raised:.1}..{hdg_cleared:?}, data stale {data_raised:.1}..{data_cleared:?}; \
         resumed {resumed:.1}; longest /control gap {gap:.2} s at {gap_at:.1}; final true |rho| {rho:.3} m"
    );
    // Four sentences per poll ($C, $GPRMC, $OSI, $ACK) and the commands' $ACKs.
    assert!(bad >= 4 * 25, "only {bad} bad checksums in 25 s");
    // The counts on /link/counters (logged every 10 s when they change) hold every error: the
    // last record, after both windows, counts at least what the events show.
    let counts = topic(m, "/link/counters")
        .into_iter()
        .rev()
        .find(|c| c["link"] == "frontseat")
        .expect("no frontseat /link/counters record");
    let count = |k: &str| counts["counts"][k].as_u64().unwrap_or(0) as usize;
    assert!(
        count("garbage") >= garbage && count("bad_checksum") >= bad && count("lines") > 1000,
        "frontseat counters {counts} against {garbage} garbage and {bad} bad-checksum events"
    );
    assert_eq!(
        bad_inside, rx_inside,
        "a line decoded inside the bad-checksum window"
    );
    assert!(commanded.is_empty(), "commanded on bad data: {commanded:?}");
    // Each is raised once its last good datum is older than its limit: that datum came up to a
    // poll (1 s) before the window, a fix is dated 1 s before it came (its latency), and the
    // breach shows at the next period.
    for (what, raised, cleared, limit, latency) in [
        ("fix", fix_raised, fix_cleared, 4.0, 1.0),
        ("heading", hdg_raised, hdg_cleared, 4.0, 0.0),
        ("data", data_raised, data_cleared, 10.0, 0.0),
    ] {
        assert!(
            raised >= b0 + limit - 1.0 - latency - 0.2 && raised < b0 + limit + PERIOD_S,
            "{what} stale raised at {raised:.1}"
        );
        let cleared = cleared.unwrap_or_else(|| panic!("{what} stale never cleared"));
        assert!(
            cleared >= b1 && cleared < b1 + 2.0 * PERIOD_S,
            "{what} stale cleared at {cleared:.1}"
        );
    }
    assert!(resumed < b1 + 2.0 * PERIOD_S, "resumed at {resumed:.1}");
    assert!(gap < MAX_GAP_S, "/control gap {gap:.2} s at {gap_at:.1}");
    assert!(rho < 1.0, "final true |rho| {rho:.2} m");
}

/// 30 s without GPS: the fix goes stale and commanding stops (the vehicle is left to the
/// frontseat: its motor idles), periods go on at the frontseat's pace, and it resumes when fixes
/// return and gets back on its circle.
#[test]
fn gps_dropout_stops_commanding_while_the_fix_is_stale() {
    let duration = 300.0;
    let run = fault_run(
        duration,
        &[r#"{kind = "gps_dropout", start_s = 130.0, end_s = 160.0}"#],
        "",
    );
    let m = &run.messages;
    let end = assert_log_complete(m, &run.report, &run.stdout, &run.log, duration, PERIOD_S);
    let off = sim_offset(m);
    let (d0, d1) = (130.0 + off, 160.0 + off);
    let (raised, cleared) = breach_window_after(m, "fix", d0);
    let cleared = cleared.expect("fix stale never cleared");
    let other = breaches_between(m, armed_at(m) + 1.0, end)
        .into_iter()
        .filter(|(_, kind)| kind != "fix")
        .collect::<Vec<_>>();
    let (age_raised, age_cleared, limit) = stale_numbers(m, "fix", raised, cleared);
    let resumed = first_command_after(m, "omp", cleared).expect("never resumed");
    let (gap, gap_at) = longest_gap(&control_times(m), armed_at(m), end);
    // The simulated vehicle: the last command times out (5 s) and the frontseat idles the motor.
    let idle = run
        .truth
        .iter()
        .filter(|r| r.t >= raised - off + 6.0 && r.t < 160.0)
        .filter(|r| r.motor != 128)
        .count();
    let rho = final_rho(&run, TARGET, 60.0);
    eprintln!(
        "gps dropout {d0:.1}..{d1:.1}: fix stale {raised:.1}..{cleared:.1} (age {age_raised} s when \
         raised, {age_cleared} s when cleared, limit {limit} s), resumed {resumed:.1}; \
         other breaches {other:?}; driven truth rows while stale {idle}; longest /control gap \
         {gap:.2} s at {gap_at:.1}; final true |rho| {rho:.3} m"
    );
    // The last fix came up to a poll (1 s) before the dropout and is dated 1 s before it came.
    assert!(
        raised >= d0 + 4.0 - 2.0 - 0.2 && raised < d0 + 4.0 + PERIOD_S,
        "fix stale raised at {raised:.1}"
    );
    assert!(
        cleared >= d1 && cleared < d1 + 1.0 + 2.0 * PERIOD_S,
        "fix stale cleared at {cleared:.1}"
    );
    // The breach carries its numbers: over the limit by less than a period when raised; when
    // cleared, the age it last had, a period before the clear (printed to 0.1 s).
    assert!(
        limit == 4.0 && (4.0..4.0 + PERIOD_S + 0.1).contains(&age_raised),
        "raised at age {age_raised} s, limit {limit} s"
    );
    assert!(
        (age_cleared - (age_raised + cleared - raised)).abs() < PERIOD_S + 0.1,
        "ages {age_raised} / {age_cleared} s over {raised:.1}..{cleared:.1}"
    );
    assert!(resumed - cleared < PERIOD_S, "resumed at {resumed:.1}");
    assert!(other.is_empty(), "other breaches: {other:?}");
    assert_eq!(
        idle, 0,
        "the vehicle was still driven while the fix was stale"
    );
    assert!(gap < MAX_GAP_S, "/control gap {gap:.2} s at {gap_at:.1}");
    assert!(rho < 1.0, "final true |rho| {rho:.2} m");
}

/// A 90 deg compass spike for 3 s: the Kalman filter's gate refuses those headings (logged), the
/// estimated yaw stays with the true one, commanding never stops, and the vehicle stays on its
/// circle by ground truth.
#[test]
fn compass_spike_is_gated_out_and_the_vehicle_stays_on_its_circle() {
    let duration = 240.0;
    let run = fault_run(
        duration,
        &[r#"{kind = "compass_spike", start_s = 150.0, duration_s = 3.0, offset_deg = 90.0}"#],
        "",
    );
    let m = &run.messages;
    let end = assert_log_complete(m, &run.report, &run.stdout, &run.log, duration, PERIOD_S);
    let off = sim_offset(m);
    let (s0, s1) = (150.0 + off, 153.0 + off);
    let armed = armed_at(m);
    let rejected_in = events_like(m, "estimator.heading", "", s0, s1 + 1.0).len();
    let rejected_all = events_like(m, "estimator.heading", "", armed, end).len();
    let breaches = breaches_between(m, armed + 1.0, end);
    let stops = commands_not(m, "omp", armed + 1.0, end - 1.0);
    // The estimated yaw against the true yaw at the same simulation time.
    let truth = &run.truth;
    let yaw_error = messages_on(m, "/estimate/pose")
        .iter()
        .filter_map(|(t, p)| {
            let q = &p["pose"]["orientation"];
            let yaw = 2.0 * q["z"].as_f64()?.atan2(q["w"].as_f64()?);
            let sim_t = t - off;
            (140.0..170.0).contains(&sim_t).then_some(())?;
            let row = truth
                .iter()
                .min_by(|a, b| (a.t - sim_t).abs().total_cmp(&(b.t - sim_t).abs()))?;
            Some(wrap_pi(yaw - row.yaw).abs())
        })
        .fold(0.0, f64::max);
    // The compass readings logged that are off the true yaw by more than 80 deg: the spike's.
    let spiked = messages_on(m, "/compass")
        .iter()
        .filter(|(t, c)| {
            let (Some(yaw), sim_t) = (c["yaw"].as_f64(), t - off) else {
                return false;
            };
            truth
                .iter()
                .min_by(|a, b| (a.t - sim_t).abs().total_cmp(&(b.t - sim_t).abs()))
                .is_some_and(|row| wrap_pi(yaw - row.yaw).abs() > 80f64.to_radians())
        })
        .count();
    let rho = true_rho(truth, TARGET, R_DES, 140.0, 210.0);
    let max_rho = rho.iter().copied().fold(0.0, f64::max);
    let (gap, gap_at) = longest_gap(&control_times(m), armed, end);
    eprintln!(
        "compass spike {s0:.1}..{s1:.1}: {spiked} readings off by > 80 deg, {rejected_in} headings \
         rejected in it ({rejected_all} in all); \
         breaches {breaches:?}; non-omp {}; max |yaw error| 140..170 s {yaw_error:.3} rad; \
         max true |rho| 140..210 s {max_rho:.3} m; longest /control gap {gap:.2} s at {gap_at:.1}",
        stops.len()
    );
    // The compass is read once per 1 s poll: the 3 s spike gives 3 (or 4) readings, all refused,
    // fewer than the 5 in a row that would make the filter take one anyway.
    assert!(
        (3..=4).contains(&rejected_in) && rejected_all == rejected_in && spiked == rejected_in,
        "{spiked} spiked readings, {rejected_in} rejected in the spike, {rejected_all} in all"
    );
    assert!(breaches.is_empty(), "breaches: {breaches:?}");
    assert!(stops.is_empty(), "stopped: {stops:?}");
    assert!(
        yaw_error < 0.2,
        "estimated yaw {yaw_error:.2} rad off the truth"
    );
    assert!(max_rho < 1.0, "true |rho| reached {max_rho:.2} m");
    assert!(gap < MAX_GAP_S, "/control gap {gap:.2} s at {gap_at:.1}");
}

/// The target jumps 22 m at 200 s: no breach, no stop; the executive logs the new target set,
/// transits and circles it (ground truth), never crossing its clearance circle.
#[test]
fn target_jump_is_followed_without_stopping() {
    let duration = 360.0;
    let safety = safety_for_other_tests();
    let run = lab_run_with(&LabSpec {
        scale: SCALE,
        duration,
        executive_extra: &safety,
        target_extra: "jumps = [{ t = 200.0, to = [30.0, 30.0] }]",
        ..LabSpec::default()
    });
    let m = &run.messages;
    let end = assert_log_complete(m, &run.report, &run.stdout, &run.log, duration, PERIOD_S);
    let off = sim_offset(m);
    let (start, _, _) = run_span(m);
    let jump = start + 200.0;
    let moved = messages_on(m, "/targets")
        .into_iter()
        .find(|(_, v)| {
            v["targets"][0]["x"].as_f64() == Some(30.0)
                && v["targets"][0]["y"].as_f64() == Some(30.0)
        })
        .map(|(t, _)| t)
        .expect("the jumped target set was never logged");
    let armed = armed_at(m);
    let breaches = breaches_between(m, armed + 1.0, end);
    let stops = commands_not(m, "omp", armed + 1.0, end - 1.0);
    // The distance error the controller sees: large at the jump, then settling on the new circle.
    let rho_after: Vec<(f64, f64)> = messages_on(m, "/control")
        .into_iter()
        .filter(|(t, _)| *t >= jump)
        .filter_map(|(t, v)| Some((t, v["rho"].as_f64()?.abs())))
        .collect();
    let rho_at_jump = rho_after
        .iter()
        .take_while(|(t, _)| *t < jump + 3.0)
        .map(|r| r.1)
        .fold(0.0, f64::max);
    let settled = rho_after
        .iter()
        .rfind(|(_, r)| *r >= 1.0)
        .map(|r| r.0)
        .unwrap_or(jump);
    let sim_jump = jump - off;
    let before = mean_sd(&true_rho(
        &run.truth,
        TARGET,
        R_DES,
        sim_jump - 60.0,
        sim_jump,
    ))
    .0;
    let after = final_rho(&run, (30.0, 30.0), 80.0);
    let closest = run
        .truth
        .iter()
        .filter(|r| r.t >= sim_jump)
        .map(|r| (r.x - 30.0).hypot(r.y - 30.0))
        .fold(f64::INFINITY, f64::min);
    let (gap, gap_at) = longest_gap(&control_times(m), armed, end);
    eprintln!(
        "jump at {jump:.1} (logged {moved:.1}); logged |rho| {rho_at_jump:.1} m at it, under 1 m from {settled:.1}; \
         true |rho| {before:.3} m before, {after:.3} m after; closest {closest:.2} m; \
         breaches {breaches:?}; non-omp {}; longest /control gap {gap:.2} s at {gap_at:.1}",
        stops.len()
    );
    assert!((moved - jump).abs() < PERIOD_S, "jump logged at {moved:.1}");
    assert!(breaches.is_empty(), "breaches: {breaches:?}");
    assert!(stops.is_empty(), "stopped: {stops:?}");
    // The vehicle was 14 to 30 m from the new target: |rho| at least 6 m right after the jump.
    assert!(
        rho_at_jump > 5.0,
        "logged |rho| only {rho_at_jump:.2} m at the jump"
    );
    assert!(settled < jump + 90.0, "|rho| above 1 m until {settled:.1}");
    assert!(
        before < 1.0 && after < 1.0,
        "true |rho| {before:.2} / {after:.2} m"
    );
    assert!(
        closest >= 4.0,
        "came within {closest:.2} m of the new target"
    );
    assert!(gap < MAX_GAP_S, "/control gap {gap:.2} s at {gap_at:.1}");
}

/// Two executives with the fleet link; vehicle 1's is stopped (SIGSTOP) for 30 mission s. Its
/// peer marks it stale and back and keeps commanding (and circling) throughout; the stopped one
/// has a 30 s hole in its records, stops commanding on its stale data once continued (refusing
/// the peer's queued, too-old reports), and resumes. Both logs are whole, both exit 0, and the
/// pair is back in antiphase by the end.
#[test]
fn silent_peer_is_dropped_and_taken_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let duration = 400.0;
    let wall = duration / SCALE;
    let sim_toml = dir.path().join("sim.toml");
    std::fs::write(&sim_toml, TWO_VEHICLE_SIM).expect("write sim config");
    let (mut sim, vehicles) = spawn_sim(
        2,
        SCALE,
        wall + 10.0,
        dir.path(),
        &[sim_toml.display().to_string()],
    );
    let (f0, f1) = (free_loopback_udp(), free_loopback_udp());
    let vehicle_tables = TWO_VEHICLE_POSES;
    let fleet = format!("{TWO_VEHICLE_FLEET}\n{}", safety_for_other_tests());
    let exec_vehicles = format!(
        "{}\n{}",
        real_vehicle(0, &vehicles[0].tcp, Some(&f0)),
        real_vehicle(1, &vehicles[1].tcp, Some(&f1))
    );
    let path = dir.path().join("mission.toml");
    std::fs::write(
        &path,
        lab_config("", vehicle_tables, &fleet, &exec_vehicles),
    )
    .expect("write config");
    let env = [("CIRCUM_E2E_FLEET_KEY", "a test key shared by both vehicles")];
    let epoch = unix_now();
    let logs: Vec<_> = (0..2)
        .map(|i| dir.path().join(format!("logs{i}")))
        .collect();
    let outs: Vec<_> = (0..2)
        .map(|i| dir.path().join(format!("run{i}.stdout")))
        .collect();
    let mut runs: Vec<Proc> = (0..2)
        .map(|i| {
            spawn_run_to(
                &path,
                i,
                SCALE,
                duration,
                &logs[i as usize],
                epoch,
                &env,
                Some(&outs[i as usize]),
            )
        })
        .collect();
    // Silence vehicle 1's executive from mission time 150 s for 30 s.
    let at = |mission_s: f64| epoch + mission_s / SCALE;
    std::thread::sleep(Duration::from_secs_f64((at(150.0) - unix_now()).max(0.0)));
    let stopped = lab_utc(epoch, SCALE);
    signal(runs[1].pid(), "STOP");
    std::thread::sleep(Duration::from_secs_f64(30.0 / SCALE));
    signal(runs[1].pid(), "CONT");
    let continued = lab_utc(epoch, SCALE);
    for run in &mut runs {
        let status = run.wait_for(Duration::from_secs_f64(wall + 20.0));
        assert!(status.success(), "circum run failed: {status:?}");
    }
    signal(sim.pid(), "INT");
    assert!(sim.wait_for(Duration::from_secs(20)).success());

    let read = |i: usize| {
        let (messages, report) = read_log(&logs[i]);
        let stdout = std::fs::read_to_string(&outs[i]).expect("stdout");
        let end = assert_log_complete(
            &messages,
            &report,
            &stdout,
            &log_file(&logs[i]),
            duration,
            PERIOD_S,
        );
        (messages, end)
    };
    let (m0, end0) = read(0);
    let (m1, end1) = read(1);

    // Vehicle 0: peer 1 goes stale (10 s) and comes back; commanding never stops.
    let peer = events_like(&m0, "safety.peer", "", stopped, end0);
    let stale = peer
        .iter()
        .find(|(_, e)| e.kind == "peer_stale" && e.number("id") == Some(1.0))
        .map(|e| e.0)
        .expect("peer 1 never went stale");
    let back = peer
        .iter()
        .find(|(t, e)| *t > stale && e.kind == "peer_back" && e.number("id") == Some(1.0))
        .map(|e| e.0)
        .expect("peer 1 never came back");
    let armed0 = armed_at(&m0);
    let stops0 = commands_not(&m0, "omp", armed0 + 1.0, end0 - 1.0);
    let rx_times: Vec<f64> = messages_on(&m0, "/fleet/rx")
        .into_iter()
        .filter(|(_, v)| v["simulated"] == false && v["id"] == 1)
        .map(|(t, _)| t)
        .collect();
    let (rx_gap, rx_gap_at) = longest_gap(&rx_times, armed0, end0);
    let (gap0, _) = longest_gap(&control_times(&m0), armed0, end0);

    // Vehicle 1: a hole of the stop's length, then a stop on stale data, then commanding again.
    let armed1 = armed_at(&m1);
    let control1 = control_times(&m1);
    let (hole, hole_at) = longest_gap(&control1, armed1, end1);
    let before_hole = longest_gap(&control1, armed1, hole_at).0;
    let after_hole = longest_gap(&control1, hole_at + hole, end1).0;
    let breach1 = breaches_between(&m1, hole_at + hole - 0.1, hole_at + hole + 5.0);
    let resumed1 =
        first_command_after(&m1, "omp", hole_at + hole).expect("vehicle 1 never resumed");
    let stop_after_hole = commands(&m1)
        .into_iter()
        .find(|(t, _)| *t >= hole_at + hole - 0.1)
        .expect("a command after the hole");

    // Ground truth: the pair back in antiphase by the end.
    let t0 = read_truth(&vehicles[0].truth);
    let t1 = read_truth(&vehicles[1].truth);
    let last = t0
        .last()
        .map(|r| r.t)
        .unwrap_or(0.0)
        .min(t1.last().map(|r| r.t).unwrap_or(0.0));
    let phase = |r: &TruthRow| (r.y - TARGET.1).atan2(r.x - TARGET.0);
    let antiphase = |from: f64, to: f64| {
        let e: Vec<f64> = t0
            .iter()
            .zip(&t1)
            .filter(|(a, _)| a.t >= from && a.t < to)
            .map(|(a, b)| (wrap_pi(phase(a) - phase(b)).abs() - std::f64::consts::PI).abs())
            .collect();
        mean_sd(&e).0
    };
    let off = sim_offset(&m0);
    let sim_stop = stopped - off;
    let settled_before = antiphase(sim_stop - 40.0, sim_stop);
    let settled_end = antiphase(last - 60.0, last - 10.0);
    // Vehicle 0 circles on alone while its peer is silent.
    let sim_cont = continued - off;
    let alone = true_rho(&t0, TARGET, R_DES, sim_stop, sim_cont + 30.0)
        .into_iter()
        .fold(0.0, f64::max);
    // Vehicle 1's socket held vehicle 0's reports from the silence: refused as too old.
    let late1 = messages_on(&m1, "/link/counters")
        .into_iter()
        .rfind(|(_, c)| c["link"] == "fleet")
        .and_then(|(_, c)| c["counts"]["late"].as_u64())
        .unwrap_or(0);
    let refused_fixes = events_like(&m1, "estimator.fix", "", hole_at + hole - 0.1, resumed1).len();
    eprintln!(
        "silent peer: stopped {stopped:.1}..{continued:.1}; v0: stale {stale:.1}, back {back:.1}, \
         non-omp {}, longest rx gap from 1 {rx_gap:.1} s at {rx_gap_at:.1}, longest /control gap \
         {gap0:.2}; v1: hole {hole:.1} s at {hole_at:.1} (others {before_hole:.2} / {after_hole:.2}), \
         first command after {stop_after_hole:?}, breaches {breach1:?}, resumed {resumed1:.1}; \
         |dgamma - pi| {settled_before:.3} before, {settled_end:.3} at the end; v0 true |rho| max \
         {alone:.2} m while alone; v1 refused {late1} late reports, {refused_fixes} fixes before resuming",
        stops0.len()
    );
    // Stale once its last report is older than peer_stale_s = 10 s: by the report's own time,
    // which is a little before it was received (the start of the gap; 0.2 s allowed).
    assert!(
        stale - rx_gap_at >= 10.0 - 0.2 && stale - rx_gap_at < 10.0 + PERIOD_S,
        "stale at {stale:.1}, last report at {rx_gap_at:.1}"
    );
    assert!(
        back >= continued - 0.5 && back < continued + 2.0 * PERIOD_S,
        "back at {back:.1}"
    );
    assert!(
        stops0.is_empty(),
        "vehicle 0 stopped commanding: {stops0:?}"
    );
    assert!(
        rx_gap > 25.0 && rx_gap < 35.0 && (rx_gap_at - stopped).abs() < 2.0,
        "rx gap {rx_gap:.1} s at {rx_gap_at:.1}"
    );
    assert!(gap0 < MAX_GAP_S, "vehicle 0 /control gap {gap0:.2} s");
    assert!(
        hole > 25.0 && hole < 35.0 && (hole_at - stopped).abs() < 2.0,
        "vehicle 1 hole {hole:.1} s at {hole_at:.1}"
    );
    assert!(
        before_hole < MAX_GAP_S && after_hole < MAX_GAP_S,
        "vehicle 1 gaps {before_hole:.2} / {after_hole:.2} s"
    );
    assert_eq!(stop_after_hole.1, "stop", "commanded on 30 s old data");
    assert!(!breach1.is_empty(), "no breach logged on the stale data");
    assert!(
        resumed1 < hole_at + hole + 10.0,
        "vehicle 1 resumed at {resumed1:.1}"
    );
    assert!(
        settled_end < 0.5,
        "|dgamma - pi| {settled_end:.2} rad at the end"
    );
    assert!(
        alone < 1.0,
        "vehicle 0 true |rho| reached {alone:.2} m while alone"
    );
    // Vehicle 0 reports once a period (~1 s): of the ~30 queued, those over max_age_s = 5 s old.
    assert!(late1 >= 20, "vehicle 1 refused only {late1} late reports");
    // The filter dead-reckoned 30 s on a command the frontseat dropped after 5 s: it gates the
    // first fixes and takes the next after 5 refusals (reset_after_rejections).
    assert!(refused_fixes <= 5, "{refused_fixes} fixes refused");
}
