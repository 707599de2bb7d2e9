//! The bench check's shell against the simulated UVC, in process on tokio's paused clock (the
//! session itself is tested pure in the bench_check crate).

use bench_check::BenchPlan;
use uvc_sim::{BehaviourProfile, VehicleConfig};

fn unattended() -> BenchPlan {
    let mut plan = BenchPlan::new("backseat.mis");
    plan.interactive = false;
    plan
}

/// The shell itself against the simulator's server in this process (an in-memory link), on
/// tokio's paused clock: the report names the server's profile, the MCAP log holds the bytes.
#[tokio::test(start_paused = true)]
async fn the_shell_against_the_server_on_paused_time() {
    use telemetry::read::LogReader;
    for name in ["stop_ignore_by_name", "hold_course_restart_by_position"] {
        let profile = BehaviourProfile::named(name).unwrap();
        let mut vehicle = VehicleConfig::default();
        vehicle.uvc.profile = profile;
        let config = uvc_sim::SimConfig {
            vehicle: vec![vehicle],
            ..uvc_sim::SimConfig::default()
        };
        let options = uvc_sim::ServeOptions {
            port: Some(0),
            memory: true,
            ..uvc_sim::ServeOptions::default()
        };
        let server = uvc_sim::Server::start(config, options).await.unwrap();
        let memory = server.endpoints()[0].memory.clone().unwrap();
        let transport = drivers::transport::TransportConfig::Memory { name: memory };
        let stream = transport
            .connect_stream(std::time::Duration::from_secs(5))
            .await
            .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let run = telemetry::write::RunInfo {
            vehicle: "bench-check".into(),
            start: std::time::SystemTime::now(),
            config_toml: String::new(),
            origin: telemetry::write::Geodetic {
                lat_deg: 0.0,
                lon_deg: 0.0,
                alt_m: 0.0,
            },
            run_id: "test".into(),
        };
        let log_config = telemetry::write::LogConfig {
            dir: dir.path().to_path_buf(),
            sync: false,
            ..Default::default()
        };
        let mut log = super::BenchLog {
            writer: telemetry::write::LogWriter::create(log_config, run).unwrap(),
        };
        let report = tokio::time::timeout(
            std::time::Duration::from_secs(600),
            super::drive(stream, unattended(), 1.0, &mut log),
        )
        .await
        .expect("within 600 s of paused time")
        .unwrap();
        assert_eq!(
            report.profile(),
            Some(profile),
            "{name}:\n{}",
            report.text()
        );
        let summary = log.writer.finish().unwrap();
        server.shutdown().await.unwrap();
        let mut reader = LogReader::open(&summary.files[0]).unwrap();
        let (mut tx, mut rx) = (String::new(), String::new());
        for _ in 0..100_000 {
            let Some(m) = reader.next_message().unwrap() else {
                break;
            };
            if let Ok(telemetry::Telemetry::FrontseatSentence(s)) = m.telemetry() {
                match s.direction {
                    telemetry::Direction::Tx => tx.push_str(&s.text),
                    telemetry::Direction::Rx => rx.push_str(&s.text),
                }
            }
        }
        assert!(tx.starts_with("$OSD,G,C,S,P,,,*"), "{tx}");
        assert!(tx.contains("$OMSTART,1,1,1,0,backseat.mis*"), "{tx}");
        assert!(tx.contains("$OMSTOP,0*06\\r\\n"), "{tx}");
        assert!(rx.contains("$ACK,1,0,0*"), "{rx}");
    }
}
