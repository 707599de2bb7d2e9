//! `make_paper_faithful` turns the compensated lag experiment's executive into the paper-faithful
//! one that configs/lag-paper-faithful.toml writes out by hand (the two files differ only there).

use executive::config::{make_paper_faithful, ExecutiveConfig};
use mission::config::MissionConfig;

fn mission(stem: &str) -> MissionConfig {
    let path = format!("{}/../configs/{stem}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("config");
    MissionConfig::from_toml_str(&text).expect("mission")
}

#[test]
fn the_compensated_executive_made_paper_faithful_is_the_hand_written_one() {
    let mut compensated = mission("lag-compensated");
    let by_hand = ExecutiveConfig::from_mission(&mission("lag-paper-faithful"))
        .expect("valid")
        .expect("has [executive]");
    let before = ExecutiveConfig::from_mission(&compensated)
        .unwrap()
        .unwrap();
    assert_ne!(
        before, by_hand,
        "the compensated executive differs to start with"
    );
    assert!(make_paper_faithful(&mut compensated));
    let made = ExecutiveConfig::from_mission(&compensated)
        .unwrap()
        .unwrap();
    assert_eq!(made, by_hand);
}

#[test]
fn a_mission_without_an_executive_is_left_alone() {
    let mut m = mission("fig2-ten-robots");
    assert!(m.executive.is_none());
    assert!(!make_paper_faithful(&mut m));
    assert!(m.executive.is_none());
}
