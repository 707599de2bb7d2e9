//! `drv`'s frontseat link state machine against the simulated Iver2 over TCP: each injected fault
//! raises the link's condition for it, and the condition clears when the fault ends.

use std::time::Duration;

use drivers::codec::SentenceCodec;
use drivers::frontseat::{Condition, FrontseatLink, HelmCommand, LinkConfig, LinkEvent, LinkState};
use drivers::sentence::{Actuators, MissionType, Mode, OmStart, Omp, SafetyError, Sentence};
use futures::{SinkExt, StreamExt};
use tokio::net::TcpStream;
use tokio::time::{timeout, Instant};
use tokio_util::codec::Framed;
use uvc_sim::{Endpoint, Fault, ServeOptions, Server, SimConfig, VehicleConfig};

const SCALE: f64 = 20.0;

/// Runs a `FrontseatLink` on the simulator's clock scale (the lab runs both at the same scale).
struct Backseat {
    link: FrontseatLink,
    io: Option<Framed<TcpStream, SentenceCodec>>,
    endpoint: Endpoint,
    epoch: Instant,
    events: Vec<LinkEvent>,
    /// Simulation clock of the last `$OSI`, and its mode.
    sim_t: f64,
    mode: Option<Mode>,
}

impl Backseat {
    fn now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64() * SCALE
    }

    /// One turn: (re)connect, poll the link, send, read for up to 5 ms of wall time.
    async fn turn(&mut self) {
        let now = self.now();
        if self.io.is_none() {
            if let Ok(Ok(s)) = timeout(
                Duration::from_millis(200),
                TcpStream::connect(self.endpoint.tcp),
            )
            .await
            {
                self.io = Some(Framed::new(s, SentenceCodec::new()));
                self.link.on_connected(now);
            }
        }
        self.link.poll(now);
        let out = self.link.take_transmits();
        let mut lost = false;
        if let Some(io) = self.io.as_mut() {
            for s in &out {
                if io.send(s).await.is_err() {
                    lost = true;
                }
            }
            if !lost {
                match timeout(Duration::from_millis(5), io.next()).await {
                    Ok(Some(Ok(decoded))) => {
                        if let Ok(sentence) = decoded.result {
                            if let Sentence::Osi(osi) = &sentence {
                                self.sim_t = osi.sim_clock_s().unwrap_or(self.sim_t);
                                self.mode = Some(osi.mode.clone());
                            }
                            let now = self.now();
                            self.link.on_sentence(now, &sentence);
                        }
                    }
                    Ok(_) => lost = true,
                    Err(_) => {}
                }
            }
        }
        if lost {
            self.io = None;
            let now = self.now();
            self.link.on_disconnected(now);
        }
        self.events.extend(self.link.take_events());
    }

    /// Turns until `done`, at most `limit` turns.
    async fn until(&mut self, what: &str, limit: usize, done: impl Fn(&Backseat) -> bool) {
        for _ in 0..limit {
            if done(self) {
                return;
            }
            self.turn().await;
        }
        panic!(
            "gave up waiting for {what}; state {:?}, conditions {:?}, sim t {}",
            self.link.state(),
            self.link.conditions(),
            self.sim_t
        );
    }

    fn raised(&self, c: &Condition) -> bool {
        self.events
            .iter()
            .any(|e| matches!(e, LinkEvent::ConditionRaised { condition, .. } if condition == c))
    }

    fn cleared(&self, c: &Condition) -> bool {
        self.cleared_since(0, c)
    }

    fn cleared_since(&self, mark: usize, c: &Condition) -> bool {
        self.events[mark..]
            .iter()
            .any(|e| matches!(e, LinkEvent::ConditionCleared { condition, .. } if condition == c))
    }
}

#[tokio::test]
async fn link_sees_each_fault_and_clears_it() {
    let vehicle = VehicleConfig {
        start_in_mission: false,
        faults: vec![
            Fault::SafetyError {
                start_s: 10.0,
                end_s: 14.0,
                code: "Sle".into(),
            },
            Fault::BadChecksum {
                start_s: 18.0,
                end_s: 24.0,
            },
            Fault::DropConnection {
                at_s: 28.0,
                duration_s: 3.0,
            },
        ],
        ..VehicleConfig::default()
    };
    let config = SimConfig {
        time_scale: SCALE,
        step_s: 0.05,
        vehicle: vec![vehicle],
        animal: Vec::new(),
        uvc: Default::default(),
    };
    let options = ServeOptions {
        port: Some(0),
        ..ServeOptions::default()
    };
    let server = Server::start(config, options).await.unwrap();
    let link_config = LinkConfig {
        poll_period_s: 0.5,
        no_data_timeout_s: 3.0,
        ..LinkConfig::default()
    };
    let mut b = Backseat {
        link: FrontseatLink::new(link_config),
        io: None,
        endpoint: server.endpoints()[0].clone(),
        epoch: Instant::now(),
        events: Vec::new(),
        sim_t: 0.0,
        mode: None,
    };
    let run = async {
        let n = 100_000;
        // No mission (S) until the operator starts the backseat mission: the link does not
        // command.
        b.until("stopped", n, |b| b.link.has(&Condition::Stopped))
            .await;
        assert!(b.raised(&Condition::LinkDown) || b.cleared(&Condition::LinkDown));
        assert_eq!(b.link.state(), LinkState::FrontseatInControl);
        let omp = Omp::from_actuators(
            Actuators::with_motor_and_fin(189, Actuators::NEUTRAL_BYTE),
            10,
        );
        let now = b.now();
        b.link.hold(now, HelmCommand::Primitive(omp));
        let start = Sentence::OmStart(OmStart {
            ignore_gps: false,
            ignore_sounder: true,
            ignore_pressure_cal: true,
            mission_type: MissionType::Normal,
            mission: "backseat.mis".into(),
            srp: None,
        });
        b.io.as_mut().unwrap().send(&start).await.unwrap();
        b.until("stopped cleared", n, |b| b.cleared(&Condition::Stopped))
            .await;
        b.until("commanding, mode M", n, |b| {
            b.link.state() == LinkState::Commanding && b.mode == Some(Mode::ManualOverride)
        })
        .await;

        // Safety error 10-14 s: raised in the window, cleared after, and commanding resumes.
        let leak = Condition::SafetyError(SafetyError::Leak);
        b.until("safety error", n, |b| b.link.has(&leak)).await;
        assert!(
            (9.0..15.0).contains(&b.sim_t),
            "safety error seen at {}",
            b.sim_t
        );
        assert_eq!(b.link.state(), LinkState::FrontseatInControl);
        b.until("safety error cleared", n, |b| b.cleared(&leak))
            .await;
        assert!(b.sim_t >= 13.5, "cleared at {}", b.sim_t);
        b.until("commanding again", n, |b| {
            b.link.state() == LinkState::Commanding
                && b.mode == Some(Mode::ManualOverride)
                && b.sim_t > 14.5
        })
        .await;

        // Bad checksums 18-24 s: nothing valid arrives, so NoData after 3 s; clears after 24.
        b.until("no data", n, |b| b.link.has(&Condition::NoData))
            .await;
        let mark = b.events.len();
        let t_nodata = b.now();
        assert!((20.0..25.5).contains(&t_nodata), "NoData at {t_nodata}");
        assert_eq!(b.link.state(), LinkState::Error);
        b.until("no data cleared", n, |b| {
            b.cleared_since(mark, &Condition::NoData)
        })
        .await;
        let t_data = b.now();
        assert!(t_data >= 23.5, "data again at {t_data}");

        // Connection dropped 28-31 s: LinkDown, then reconnected and commanding.
        let downs = |b: &Backseat| {
            b.events
                .iter()
                .filter(|e| {
                    matches!(
                        e,
                        LinkEvent::ConditionRaised {
                            condition: Condition::LinkDown,
                            ..
                        }
                    )
                })
                .count()
        };
        let before = downs(&b);
        b.until("link down", n, |b| downs(b) > before).await;
        let t_down = b.now();
        assert!((26.0..31.5).contains(&t_down), "link down at {t_down}");
        b.until("reconnected, commanding", n, |b| {
            b.link.state() == LinkState::Commanding
                && b.mode == Some(Mode::ManualOverride)
                && b.sim_t > 31.0
        })
        .await;
        assert!(!b.link.has(&Condition::LinkDown));
    };
    timeout(Duration::from_secs(60), run)
        .await
        .expect("within 60 s of wall time");
    server.shutdown().await.unwrap();
}
