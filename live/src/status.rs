//! One status row per vehicle (`/status`, `circum.VehicleStatus`) from the [`FleetView`] (pure).

use telemetry::live::{LinkHealth, VehicleStatus};
use telemetry::Timestamp;

use crate::view::{FleetView, VehicleView};

/// How the link column is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkSource {
    /// On the vehicle: the frontseat link's own state.
    Frontseat,
    /// Ashore: heard from over the fleet link within `silent_after_s` (mission seconds).
    Fleet { silent_after_s: f64 },
}

/// The row of vehicle `id` at mission time `now`.
pub fn status_row(view: &FleetView, id: u32, now: f64, link: LinkSource) -> VehicleStatus {
    let empty = VehicleView::default();
    let v = view.vehicles.get(&id).unwrap_or(&empty);
    let age = |t: Option<f64>| t.map(|t| (now - t).max(0.0));
    let (health, warning) = match link {
        LinkSource::Frontseat => (
            match v.frontseat_link.as_deref() {
                None => LinkHealth::Unknown,
                // The frontseat link's states with data flowing.
                Some("Listening" | "Commanding" | "FrontseatInControl") => LinkHealth::Up,
                Some(_) => LinkHealth::Down,
            },
            None,
        ),
        LinkSource::Fleet { silent_after_s } => match age(v.last_peer_t) {
            None => (LinkHealth::Unknown, Some("never heard from".to_string())),
            Some(a) if a > silent_after_s => (
                LinkHealth::Silent,
                Some(format!("not heard from for {a:.0} s")),
            ),
            Some(_) => (LinkHealth::Up, None),
        },
    };
    let control = v.control.as_ref();
    VehicleStatus {
        timestamp: Timestamp::from_secs(now),
        vehicle: id,
        link: health,
        frontseat_link: v.frontseat_link.clone(),
        frontseat_mode: v.frontseat_mode.clone(),
        frontseat_error: v.frontseat_error.clone(),
        battery_percent: v.battery_percent,
        leak: v.leak,
        mission_state: control.map(|c| c.state).or(v.reported_state),
        rho: control.and_then(|c| c.rho),
        beta: control.and_then(|c| c.beta),
        e: control.and_then(|c| c.e),
        fix_age_s: age(v.last_fix_t),
        peer_report_age_s: age(v.last_peer_t),
        safety: v.safety.values().cloned().collect(),
        warning,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use telemetry::{
        Condition, ControlState, Direction, EnuFix, FrontseatState, LinkState, LogEvent, LogLevel,
        MissionState, PeerReport, Telemetry,
    };

    /// The frontseat's state in mode `mode` with the battery at `battery` % and the leak flag.
    fn frontseat(mode: &str, battery: f64, leak: bool) -> Telemetry {
        Telemetry::FrontseatState(FrontseatState {
            t: 2.0,
            mode: mode.into(),
            accepts_commands: true,
            fault: None,
            power_fault: None,
            battery_percent: Some(battery),
            leak: Some(leak),
        })
    }

    /// A `/conditions` record: `kind` raised or cleared, in the words `text`.
    fn condition(source: &str, kind: &str, raised: bool, text: &str) -> Telemetry {
        Telemetry::Condition(Condition {
            t: 5.0,
            source: source.into(),
            kind: kind.into(),
            raised,
            numbers: Default::default(),
            text: text.into(),
        })
    }

    #[test]
    fn the_row_reads_link_frontseat_battery_control_ages_and_safety() {
        let mut view = FleetView::new(10, 1.0);
        view.ingest(
            1,
            1.0,
            &Telemetry::LinkState(LinkState {
                link: "frontseat".into(),
                state: "Commanding".into(),
                previous: Some("Listening".into()),
                detail: String::new(),
            }),
        );
        view.ingest(1, 2.0, &frontseat("ManualOverride", 87.5, false));
        view.ingest(
            1,
            3.0,
            &Telemetry::EnuFix(EnuFix {
                t: 2.5,
                x: 0.0,
                y: 0.0,
                z: 0.0,
                source: "gprmc".into(),
                accepted: true,
            }),
        );
        view.ingest(
            1,
            4.0,
            &Telemetry::ControlState(ControlState {
                t: 4.0,
                state: MissionState::Circumnavigate,
                target_index: Some(0),
                rho: Some(0.25),
                beta: Some(-0.1),
                gamma: Some(1.0),
                e: Some(0.05),
                e_next: None,
                cluster: Some(0),
                guard: None,
                v: 0.5,
                omega: 0.06,
                order_index: Some(1),
                compute_us: 12.0,
            }),
        );
        view.ingest(
            1,
            4.5,
            &Telemetry::PeerReport(PeerReport {
                direction: Direction::Rx,
                id: 2,
                t: 4.4,
                x: 1.0,
                y: 2.0,
                yaw: 0.0,
                v: 0.5,
                omega: 0.0,
                order_index: Some(0),
                cluster: None,
                state: MissionState::Circumnavigate,
                simulated: false,
            }),
        );
        let safety = |kind, raised, text| condition("safety", kind, raised, text);
        view.ingest(1, 5.0, &safety("fix", true, "fix stale: 4.5 s > 4.0 s"));
        view.ingest(1, 5.0, &safety("region", true, "outside the region"));
        // Cleared with the numbers it had last, not those it was raised with: by its kind.
        view.ingest(1, 5.5, &safety("fix", false, "fix stale: 5.9 s > 4.0 s"));

        let row = status_row(&view, 1, 6.0, LinkSource::Frontseat);
        assert_eq!(row.vehicle, 1);
        assert_eq!(row.link, LinkHealth::Up);
        assert_eq!(row.frontseat_mode.as_deref(), Some("ManualOverride"));
        assert_eq!(row.frontseat_error.as_deref(), Some("none"));
        assert_eq!(row.battery_percent, Some(87.5));
        assert_eq!(row.leak, Some(false));
        assert_eq!(row.mission_state, Some(MissionState::Circumnavigate));
        assert_eq!(
            (row.rho, row.beta, row.e),
            (Some(0.25), Some(-0.1), Some(0.05))
        );
        assert_eq!(row.fix_age_s, Some(3.5));
        assert_eq!(row.peer_report_age_s, Some(1.5));
        assert_eq!(row.safety, vec!["outside the region".to_string()]);
        assert_eq!(row.warning, None);
        assert_eq!(row.timestamp.as_secs(), 6.0);
    }

    /// A leak and a battery fault reach the row: the leak flag from `/frontseat/status`, and the
    /// power fault the executive raises on it in the safety list until it clears.
    #[test]
    fn a_leak_and_a_battery_fault_show_in_the_row() {
        let mut view = FleetView::new(10, 1.0);
        view.ingest(1, 2.0, &frontseat("Normal", 12.0, true));
        let fault = |raised| {
            let text = "power fault: leak ($OPI leak flag 1)";
            condition("safety", "power_fault", raised, text)
        };
        view.ingest(1, 2.0, &fault(true));
        let row = status_row(&view, 1, 3.0, LinkSource::Frontseat);
        assert_eq!(row.leak, Some(true));
        assert_eq!(row.battery_percent, Some(12.0));
        assert_eq!(
            row.safety,
            vec!["power fault: leak ($OPI leak flag 1)".to_string()]
        );
        // the flag and the fault clear with the next $OPI and the executive's event
        view.ingest(1, 4.0, &frontseat("Normal", 12.0, false));
        view.ingest(1, 4.0, &fault(false));
        let row = status_row(&view, 1, 5.0, LinkSource::Frontseat);
        assert_eq!(row.leak, Some(false));
        assert!(row.safety.is_empty(), "{:?}", row.safety);
    }

    #[test]
    fn the_tracker_s_conditions_show_beside_the_safety_ones_until_cleared() {
        let mut view = FleetView::new(10, 1.0);
        let link = |raised| condition("safety", "frontseat_link", raised, "frontseat link down");
        view.ingest(1, 1.0, &link(true));
        let close = |raised, text| condition("tracker", "too_close", raised, text);
        view.ingest(
            1,
            2.0,
            &close(true, "too close to the estimate: 3.2 m < 5 m"),
        );
        // An event in a condition's words is no condition: only `/conditions` raises one.
        let words = LogEvent::new(
            2.0,
            LogLevel::Error,
            "safety",
            "fix_raised",
            "breach: not a condition",
        );
        view.ingest(1, 2.0, &Telemetry::LogEvent(words));
        let row = |view: &FleetView| status_row(view, 1, 6.0, LinkSource::Frontseat).safety;
        assert_eq!(
            row(&view),
            vec![
                "frontseat link down".to_string(),
                "too close to the estimate: 3.2 m < 5 m".to_string()
            ]
        );
        view.ingest(
            1,
            3.0,
            &close(false, "too close to the estimate: 4.1 m < 5 m"),
        );
        let lost = |raised, text| condition("tracker", "track_lost", raised, text);
        view.ingest(1, 3.0, &lost(true, "track lost: no detection for 31.0 s"));
        assert_eq!(
            row(&view),
            vec![
                "frontseat link down".to_string(),
                "track lost: no detection for 31.0 s".to_string()
            ]
        );
        view.ingest(1, 4.0, &lost(false, "track lost: no detection for 45.5 s"));
        view.ingest(1, 4.0, &link(false));
        assert!(row(&view).is_empty());
    }

    #[test]
    fn a_frontseat_link_not_connected_is_down_and_an_unseen_one_unknown() {
        let mut view = FleetView::new(10, 1.0);
        assert_eq!(
            status_row(&view, 4, 0.0, LinkSource::Frontseat).link,
            LinkHealth::Unknown
        );
        view.ingest(
            4,
            1.0,
            &Telemetry::LinkState(LinkState {
                link: "frontseat".into(),
                state: "Error".into(),
                previous: Some("Commanding".into()),
                detail: String::new(),
            }),
        );
        assert_eq!(
            status_row(&view, 4, 1.0, LinkSource::Frontseat).link,
            LinkHealth::Down
        );
    }

    #[test]
    fn ashore_a_vehicle_silent_too_long_is_flagged() {
        let mut view = FleetView::new(10, 1.0);
        let link = LinkSource::Fleet {
            silent_after_s: 10.0,
        };
        let never = status_row(&view, 2, 0.0, link);
        assert_eq!(never.link, LinkHealth::Unknown);
        assert!(never.warning.is_some());
        let report = PeerReport {
            direction: Direction::Rx,
            id: 2,
            t: 1.0,
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            v: 0.0,
            omega: 0.0,
            order_index: None,
            cluster: None,
            state: MissionState::Transit,
            simulated: false,
        };
        view.ingest(2, 1.0, &Telemetry::PeerReport(report));
        let fresh = status_row(&view, 2, 5.0, link);
        assert_eq!(
            (fresh.link, fresh.warning.as_deref()),
            (LinkHealth::Up, None)
        );
        assert_eq!(fresh.mission_state, Some(MissionState::Transit));
        let silent = status_row(&view, 2, 12.5, link);
        assert_eq!(silent.link, LinkHealth::Silent);
        assert_eq!(silent.warning.as_deref(), Some("not heard from for 12 s"));
    }
}
