//! The shore station's target feed end to end: `circum run` with `[executive.target_feed]` on
//! loopback against one `circum uvc-sim` vehicle at time scale 40. The test process is the shore
//! station: it encodes `FeedTargets` datagrams with the real `drivers::fleet` sender and key and
//! sends them with a std UDP socket; the MCAP log and the simulator's truth judge the result.

use std::net::UdpSocket;
use std::time::Duration;

use crate::common::*;
use drivers::fleet::{encode, Datagram, FleetKey, Sender};
use executive::FeedTargets;
use mission::targets::Target;

const SCALE: f64 = 40.0;
/// Mission seconds the executive runs (13.5 s of wall time).
const DURATION: f64 = 540.0;
/// A period runs on each `$OSI` answer (1 s) or, with none, after 1.5 to 1.75 s.
const PERIOD_S: f64 = 1.75;
const R_DES: f64 = 8.0;
/// The configured target (`lab_config`) and where the feed moves it.
const CONFIGURED: (f64, f64) = (20.0, 10.0);
const FED: (f64, f64) = (45.0, 30.0);
/// Where the refused datagrams would put it (far from both: any effect would show).
const DECOY: (f64, f64) = (-20.0, 45.0);
/// Mission times (after the executive's start) of the shore station's sends.
const FEED_AT: f64 = 220.0;
const FORGED_AT: f64 = 260.0;
const REPLAY_AT: f64 = 265.0;
const STALE_AT: f64 = 270.0;
/// Keyed, fresh and in sequence, but no target set to take (issue 28, item 9): an empty set, a
/// point at 1e300 and a set whose time of validity is 1e6 s old, each more than the 10 s apart
/// the refusals are said at.
const IMPLAUSIBLE_AT: [f64; 3] = [280.0, 295.0, 310.0];
/// The feed's max age, mission seconds (0.5 s of wall time at scale 40: loopback delivers in
/// well under a millisecond, so only the stale datagram is late).
const MAX_AGE_S: f64 = 20.0;
const KEY_ENV: &str = "CIRCUM_E2E_FEED_KEY";
const KEY: &str = "feed-key-0123456789abcdef0123456789abcdef";
const OTHER_KEY: &str = "not-the-feed-key-0123456789abcdef01234567";
/// The shore station's sender id (not a vehicle's: the vehicle refuses its own id as from_self).
const SHORE_ID: u32 = 100;

fn feed(t: f64, (x, y): (f64, f64)) -> FeedTargets {
    FeedTargets {
        t,
        targets: vec![Target::at(x, y)],
    }
}

fn first_target(v: &serde_json::Value) -> (f64, f64) {
    (
        v["targets"][0]["x"].as_f64().unwrap_or(f64::NAN),
        v["targets"][0]["y"].as_f64().unwrap_or(f64::NAN),
    )
}

/// Sleeps until mission time `t` (s) on the clock with `epoch` (unix s), at most 30 s.
fn sleep_until_mission(epoch: f64, t: f64) {
    let wait = (t / SCALE - (unix_now() - epoch)).clamp(0.0, 30.0);
    std::thread::sleep(Duration::from_secs_f64(wait));
}

/// The executive's UTC now: the lab's simulated clock that reads `epoch` at `epoch` (its
/// `--epoch-unix`) and runs at the time scale.
fn mission_now(epoch: f64) -> f64 {
    epoch + (unix_now() - epoch) * SCALE
}

/// What the shore station sent and when (mission time it stamped).
struct Sent {
    feed: f64,
    forged: f64,
    replay: f64,
    stale: f64,
    implausible: [f64; 3],
}

/// The shore station: one accepted feed, then a forged, a replayed and a stale datagram and
/// three implausible sets, each sent once (loopback does not lose datagrams) at its mission time.
fn shore_station(epoch: f64, feed_address: &str) -> Sent {
    let key = FleetKey::new(KEY.as_bytes().to_vec()).expect("feed key");
    let other = FleetKey::new(OTHER_KEY.as_bytes().to_vec()).expect("other key");
    let shore_epoch = drivers::fleet::boot_epoch_now();
    let mut sender = Sender::new(SHORE_ID, shore_epoch, &key);
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind shore socket");
    let send = |bytes: &[u8]| {
        let n = socket.send_to(bytes, feed_address).expect("send to feed");
        assert_eq!(n, bytes.len());
    };

    sleep_until_mission(epoch, FEED_AT);
    let feed_t = mission_now(epoch);
    send(
        &sender
            .encode(feed_t, &feed(feed_t, FED))
            .expect("encode feed"),
    );

    // Forged: a sender with the wrong key, fresh timestamp and sequence.
    sleep_until_mission(epoch, FORGED_AT);
    let forged_t = mission_now(epoch);
    let mut forger = Sender::new(SHORE_ID, shore_epoch, &other);
    send(
        &forger
            .encode(forged_t, &feed(forged_t, DECOY))
            .expect("encode forged"),
    );

    // Replayed: properly keyed and fresh, but the accepted datagram's (epoch, seq) again, so
    // only the sequence check can refuse it.
    sleep_until_mission(epoch, REPLAY_AT);
    let replay_t = mission_now(epoch);
    let replayed = Datagram {
        sender: SHORE_ID,
        epoch: shore_epoch,
        seq: 0,
        sent_at: replay_t,
        payload: feed(replay_t, DECOY),
    };
    send(&encode(&key, &replayed).expect("encode replay"));

    // Stale: keyed, next sequence number, stamped ten max ages ago.
    sleep_until_mission(epoch, STALE_AT);
    let stale_t = mission_now(epoch) - 10.0 * MAX_AGE_S;
    send(
        &sender
            .encode(stale_t, &feed(stale_t, DECOY))
            .expect("encode stale"),
    );
    let mut implausible = [0.0; 3];
    for (k, at) in IMPLAUSIBLE_AT.iter().enumerate() {
        sleep_until_mission(epoch, *at);
        let t = mission_now(epoch);
        let set = match k {
            0 => FeedTargets {
                t,
                targets: Vec::new(),
            },
            1 => FeedTargets {
                t,
                targets: vec![Target::at(1e300, 0.0)],
            },
            _ => feed(t - 1e6, DECOY),
        };
        send(&sender.encode(t, &set).expect("encode implausible"));
        implausible[k] = t;
    }
    Sent {
        implausible,
        feed: feed_t,
        forged: forged_t,
        replay: replay_t,
        stale: stale_t + 10.0 * MAX_AGE_S,
    }
}

/// The vehicle circles the configured target; an accepted feed moves it to (45, 30), logged on
/// /targets with source "feed", and the vehicle transits to and circles it at R_des; a forged, a
/// replayed and a stale datagram are refused, move nothing and are counted on /link/counters
/// (link "targets"); three implausible sets are refused by the core, each said on /events with
/// its numbers, and the targets in use stay; the run exits 0 with its log whole.
#[test]
fn shore_station_feed_moves_the_target_and_refused_datagrams_do_not() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wall = DURATION / SCALE;
    let (mut sim, vehicles) = spawn_sim(1, SCALE, wall + 3.0, dir.path(), &[]);
    let feed_address = free_loopback_udp();
    let target_feed = format!(
        "[executive.target_feed]\nbind = \"{feed_address}\"\nrate_hz = 1.0\nkey_env = \"{KEY_ENV}\"\nmax_age_s = {MAX_AGE_S}\n"
    );
    let config = lab_config(
        "",
        VEHICLE_0,
        &target_feed,
        &real_vehicle(0, &vehicles[0].tcp, None),
    );
    let path = dir.path().join("mission.toml");
    std::fs::write(&path, config).expect("write config");
    let logs = dir.path().join("logs");
    let out = dir.path().join("run.stdout");
    let epoch = unix_now();
    let mut run = spawn_run_to(
        &path,
        0,
        SCALE,
        DURATION,
        &logs,
        epoch,
        &[(KEY_ENV, KEY)],
        Some(&out),
    );
    // The executive's mission clock is ours (its --epoch-unix); it starts at about 0 s.
    let sent = shore_station(epoch, &feed_address);
    let status = run.wait_for(Duration::from_secs_f64(wall + 20.0));
    assert!(status.success(), "circum run failed: {status:?}");
    signal(sim.pid(), "INT");
    let status = sim.wait_for(Duration::from_secs(20));
    assert!(status.success(), "uvc-sim failed: {status:?}");

    let truth = read_truth(&vehicles[0].truth);
    let (m, report) = read_log(&logs);
    let stdout = std::fs::read_to_string(&out).expect("run stdout");
    // (4) Exit 0 (above) and the log whole: every message the executive wrote, up to the end.
    let end = assert_log_complete(&m, &report, &stdout, &log_file(&logs), DURATION, PERIOD_S);
    let off = sim_offset(&m);
    let (start, _, _) = run_span(&m);

    // (2) The feed's set was logged with source "feed" when it arrived, then again every 10 s
    // to the end, always at (45, 30); no configured set after it.
    let targets = messages_on(&m, "/targets");
    let fed: Vec<&(f64, serde_json::Value)> = targets
        .iter()
        .filter(|(_, v)| v["source"] == "feed")
        .collect();
    let (fed_logged, fed_body) = fed.first().expect("no feed target set logged");
    let fed_logged = *fed_logged;
    assert!(
        fed.iter().all(
            |(_, v)| first_target(v) == FED && v["targets"].as_array().map(Vec::len) == Some(1)
        ),
        "feed target sets logged: {fed:?}"
    );
    assert!(
        (fed_logged - sent.feed).abs() < 1.0,
        "feed sent at {:.2}, logged at {fed_logged:.2}: {fed_body}",
        sent.feed
    );
    let fed_times: Vec<f64> = fed.iter().map(|(t, _)| *t).collect();
    let (relog, relog_at) = longest_gap(&fed_times, fed_logged, end);
    let relog_end = end - fed_times[fed_times.len() - 1];
    // Re-logged on the first period 10 s after the last record; periods come at most 1.75 s
    // apart, once measured 2.76 s after a wall stall (executive_faults' MAX_GAP_S): 10 + 3.5 s.
    assert!(
        relog < 13.5 && relog_end < 13.5,
        "feed set re-logged with a {relog:.2} s gap at {relog_at:.1}, {relog_end:.2} s before the end"
    );
    let config_sets: Vec<f64> = targets
        .iter()
        .filter(|(_, v)| v["source"] == "config")
        .map(|(t, _)| *t)
        .collect();
    assert!(
        config_sets.iter().all(|t| *t < fed_logged),
        "configured set logged after the feed: {config_sets:?}"
    );
    assert!(
        !targets.iter().any(|(_, v)| first_target(v) == DECOY),
        "a refused datagram's target was logged"
    );

    // (3) Refused: the last "targets" counters show one each of forged, replayed and late, and
    // nothing else; the link accepts the three implausible sets (keyed, fresh, in sequence), the
    // core refuses what they hold.
    let counters: Vec<(f64, serde_json::Value)> = messages_on(&m, "/link/counters")
        .into_iter()
        .filter(|(_, v)| v["link"] == "targets")
        .collect();
    let count = |v: &serde_json::Value, k: &str| v["counts"][k].as_u64().unwrap_or(u64::MAX);
    let (last_t, last) = counters.last().expect("no /link/counters for link targets");
    for (k, want) in [
        ("accepted", 4),
        ("forged", 1),
        ("replayed", 1),
        ("late", 1),
        ("future", 0),
        ("malformed", 0),
        ("from_self", 0),
    ] {
        assert_eq!(count(last, k), want, "{k} in {last}");
    }
    // Each refusal is logged when it happens (within a second of mission time of its send).
    for (k, n, at) in [
        ("forged", 1, sent.forged),
        ("replayed", 1, sent.replay),
        ("late", 1, sent.stale),
    ] {
        let logged = counters
            .iter()
            .find(|(_, v)| count(v, k) == n)
            .map(|(t, _)| *t)
            .unwrap_or_else(|| panic!("{k} = {n} never logged: {counters:?}"));
        assert!(
            (logged - at).abs() < 1.0,
            "{k} sent at {at:.2}, counted at {logged:.2}"
        );
    }

    let refusals: Vec<(f64, String)> = events(&m)
        .into_iter()
        .filter(|(_, e)| e.name == "feed.refused" && e.kind == "refused")
        .map(|(t, e)| (t, e.message))
        .collect();
    assert_eq!(refusals.len(), 3, "{refusals:?}");
    for ((logged, text), (at, says)) in refusals.iter().zip(sent.implausible.iter().zip([
        "target set refused: the set is empty; the targets in use stay (as for a stale feed)",
        "target set refused: point 0: (1e300, 0) m is beyond 1000 km of the mission's origin",
        "s old, more than max_age_s 20 s; the targets in use stay",
    ])) {
        assert!(
            (logged - at).abs() < 1.0,
            "sent at {at:.2}, refused at {logged:.2}"
        );
        assert!(text.contains(says), "wanted {says:?} in {text:?}");
    }
    crate::assert_no_debug_text(events(&m).iter().map(|(_, e)| e.message.as_str()));
    assert!(
        targets.iter().all(|(_, v)| first_target(v).0.abs() < 1e3),
        "an implausible target set was logged as taken"
    );

    // (1) Before the feed the vehicle circles the configured target: true |rho| over the 80 s
    // before it.
    let sim_feed = fed_logged - off;
    let before = true_rho(&truth, CONFIGURED, R_DES, sim_feed - 80.0, sim_feed);
    assert!(before.len() > 600, "only {} truth rows", before.len());
    let (before_mean, before_sd) = mean_sd(&before);
    let before_max = before.iter().copied().fold(0.0, f64::max);

    // (2) After it: transits to the new target and circles it at R_des over the last 150 s of
    // commanding, never closer than the clearance circle less the turning radius.
    let rows = commanded_rows(&truth, 5.0);
    let sim_end = rows.last().expect("commanded rows").t;
    let after = true_rho(&rows, FED, R_DES, sim_end - 150.0, sim_end + 1.0);
    assert!(after.len() > 1000, "only {} truth rows", after.len());
    let (after_mean, after_sd) = mean_sd(&after);
    let after_max = after.iter().copied().fold(0.0, f64::max);
    let closest = rows
        .iter()
        .filter(|r| r.t >= sim_feed)
        .map(|r| (r.x - FED.0).hypot(r.y - FED.1))
        .fold(f64::INFINITY, f64::min);
    // The controller's own rho: first under 1 m (arrival on the new circle) after the feed.
    let arrived = messages_on(&m, "/control")
        .into_iter()
        .filter(|(t, _)| *t > fed_logged + 5.0)
        .find(|(_, v)| v["rho"].as_f64().is_some_and(|r| r.abs() < 1.0))
        .map(|(t, _)| t)
        .expect("never reached the new circle");
    // The refused datagrams moved nothing: after them the vehicle still circles (45, 30).
    let sim_refused = sent.implausible[2] - off;
    let after_refused = true_rho(&rows, FED, R_DES, sim_refused + 60.0, sim_end + 1.0);
    let decoy_closest = rows
        .iter()
        .filter(|r| r.t >= sim_refused)
        .map(|r| (r.x - DECOY.0).hypot(r.y - DECOY.1))
        .fold(f64::INFINITY, f64::min);

    eprintln!(
        "run {start:.1}..{end:.1}; feed sent {:.1}, logged {fed_logged:.1}; arrived {:.1} s after; \
         true |rho| before: mean {before_mean:.3} sd {before_sd:.3} max {before_max:.3} m; \
         after: mean {after_mean:.3} sd {after_sd:.3} max {after_max:.3} m; closest {closest:.2} m; \
         decoy closest {decoy_closest:.1} m; feed re-logged: longest gap {relog:.2} s, {relog_end:.2} s \
         before the end; counters last at {last_t:.1}: {last}",
        sent.feed,
        arrived - fed_logged,
    );
    // Tolerances as the lab test's (GPS noise 0.5 m per axis; mean 1.0 m, sd 0.5 m): measured
    // here (10 runs, one with the 2 cores loaded) before the feed 0.14 to 0.23 m mean, 0.09 to
    // 0.14 m sd; on the fed target over the last 150 s 0.08 to 0.25 m mean, 0.06 to 0.07 m sd,
    // max 0.24 to 0.38 m. The max bound,
    // 1.5 m (three times the GPS noise), fails a vehicle that leaves the circle even briefly.
    assert!(
        before_mean < 1.0 && before_sd < 0.5,
        "before the feed: true |rho| mean {before_mean:.2} m, sd {before_sd:.2} m"
    );
    assert!(
        after_mean < 1.0 && after_sd < 0.5 && after_max < 1.5,
        "on the fed target: true |rho| mean {after_mean:.2} m, sd {after_sd:.2} m, max {after_max:.2} m"
    );
    assert!(
        !after_refused.is_empty() && mean_sd(&after_refused).0 < 1.0,
        "not on the fed circle after the refused datagrams"
    );
    // The decoy is 58 m from the fed circle's centre: a vehicle that went for it would pass
    // within R_des + 2 m of it.
    assert!(
        decoy_closest > R_DES + 20.0,
        "came within {decoy_closest:.1} m of a refused datagram's target"
    );
    // The transit comes from outside the new circle: measured closest 7.58 to 7.65 m; 6 m fails
    // an inward overshoot of more than 2 m (the clearance circle R_des - rho_o is 5 m).
    assert!(
        closest >= 6.0,
        "came within {closest:.2} m of the fed target"
    );
    // About 24 m from the old circle to the new one at 0.56 m/s is 43 s; measured 45 to 47 s to
    // |rho| < 1 m; 90 s is twice that.
    assert!(
        arrived - fed_logged < 90.0,
        "reached the new circle only {:.1} s after the feed",
        arrived - fed_logged
    );
}
