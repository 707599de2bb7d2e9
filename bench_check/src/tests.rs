//! The bench check against the simulated UVC, pure: the session and a `SimVehicle` on one
//! stepped clock, for every profile.

use super::{BenchPlan, BenchSession, Output, Report};
use uvc_sim::inbound::{read_line, Inbound};
use uvc_sim::{BehaviourProfile, SimVehicle, VehicleConfig};

fn vehicle(profile: BehaviourProfile) -> SimVehicle {
    let mut config = VehicleConfig::default();
    config.uvc.profile = profile;
    SimVehicle::new(config).expect("the default vehicle")
}

/// The session and the vehicle on one clock: every line sent is answered at once, time moves to
/// the session's next deadline in 0.05 s physics steps. Bounded in loop turns.
fn run_pure(mut v: SimVehicle, plan: BenchPlan) -> (Report, Vec<String>) {
    let dt = 0.05;
    let mut session = BenchSession::new(plan, 0.0);
    let mut said = Vec::new();
    let mut sent_lines = 0;
    for _ in 0..100_000 {
        let mut replies: Vec<u8> = Vec::new();
        while let Some(output) = session.poll_output() {
            match output {
                Output::Send(bytes) => {
                    sent_lines += 1;
                    for line in bytes.split(|&b| b == b'\n').filter(|l| !l.is_empty()) {
                        let line = line.strip_suffix(b"\r").unwrap_or(line);
                        if let Inbound::Request(request) = read_line(line) {
                            let answer = v.handle(&request);
                            replies.extend(uvc_sim::wire::lines_of(&answer).concat().bytes());
                        }
                    }
                }
                Output::Say(text) => said.push(text),
                Output::Done(report) => {
                    assert!(sent_lines > 20, "{sent_lines} lines sent");
                    return (report, said);
                }
                Output::AwaitOperator => panic!("a --yes session waits for no one"),
                Output::Bytes { .. } | Output::Event(..) => {}
            }
        }
        if !replies.is_empty() {
            session.handle_bytes(v.time(), &replies);
            continue;
        }
        // the vehicle's clock is the session's: stepped to the deadline (or a step past it)
        let next = session
            .poll_timeout()
            .expect("a running session has a deadline");
        while v.time() < next - 1e-9 {
            v.step(dt);
        }
        session.handle_timeout(v.time());
    }
    panic!("the session did not end in 100000 turns");
}

fn unattended() -> BenchPlan {
    let mut plan = BenchPlan::new("backseat.mis");
    plan.interactive = false;
    plan
}

#[test]
fn the_report_names_the_profile_the_simulator_ran_for_every_profile() {
    for profile in BehaviourProfile::all() {
        let (report, _) = run_pure(vehicle(profile), unattended());
        assert_eq!(
            report.profile(),
            Some(profile),
            "{}:\n{}",
            profile.name(),
            report.text()
        );
        assert!(report.stopped, "{}", report.text());
        assert!(
            report
                .text()
                .contains(&format!("profile: {}\n", profile.name())),
            "{}",
            report.text()
        );
        // The file it writes is the profile the simulator loads.
        let file = profile.to_toml("bench");
        assert_eq!(BehaviourProfile::from_toml(&file), Ok(profile));
    }
}

#[test]
fn each_step_says_what_to_watch_and_what_it_saw() {
    let (report, said) = run_pure(vehicle(BehaviourProfile::default()), unattended());
    assert_eq!(report.steps.len(), 12);
    assert!(said[0].starts_with("step 1 of 12: $OSD,G,C,S,P,,, (Goby's request)\n  watch: "));
    let lapse = &report.steps[6];
    assert!(
        lapse.sent.iter().any(|s| s == "OMP,8080808090,00,3"),
        "{lapse:?}"
    );
    assert!(
        lapse
            .observed
            .iter()
            .any(|o| o.contains("mode N, motor byte 0x80")),
        "{lapse:?}"
    );
    // the stopped vehicle refuses $OMS with 45
    let after_stop = &report.steps[10];
    assert!(
        after_stop
            .observed
            .iter()
            .any(|o| o.contains("refused: a mission must be running (45)")),
        "{after_stop:?}"
    );
}

#[test]
fn a_vehicle_that_answers_nothing_leaves_every_point_undetermined() {
    // Nothing sent reaches it: the session runs its steps out and names no profile.
    let mut v = vehicle(BehaviourProfile::default());
    let plan = unattended();
    let longest = plan.longest_session_s();
    let mut session = BenchSession::new(plan, 0.0);
    let mut report = None;
    for _ in 0..10_000 {
        while let Some(o) = session.poll_output() {
            if let Output::Done(r) = o {
                report = Some(r);
            }
        }
        if report.is_some() {
            break;
        }
        let next = session.poll_timeout().expect("deadline");
        while v.time() < next - 1e-9 {
            v.step(0.05);
        }
        session.handle_timeout(v.time());
    }
    let report = report.expect("the session ends");
    assert_eq!(report.profile(), None);
    assert!(report.command_lapse.is_err() && report.repeated_omstart.is_err());
    assert!(report.osd_letters.is_err());
    assert!(!report.stopped);
    assert!(report
        .text()
        .contains("WARNING: the last $OMSTOP was never acknowledged"));
    // each step may end up to one 0.05 s physics step late
    assert!(
        v.time() <= longest + 12.0 * 0.05 + 1e-6,
        "{} s > {longest} s",
        v.time()
    );
    assert!(
        v.time() >= longest - 0.1,
        "every step waits its whole time: {} s",
        v.time()
    );
}

#[test]
fn a_bad_plan_is_refused_with_its_numbers() {
    let mut plan = unattended();
    plan.small_motor = 0x80;
    assert!(plan.validate().unwrap_err().contains("0x80 is neutral"));
    let mut plan = unattended();
    plan.lapse_timeout_s = 0;
    assert!(plan.validate().unwrap_err().contains("lapse 0 s"));
    let mut plan = unattended();
    plan.mission = "a,b".into();
    assert!(plan.validate().is_err());
    assert_eq!(unattended().validate(), Ok(()));
}
