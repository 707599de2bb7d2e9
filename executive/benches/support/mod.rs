//! What the executive's benches feed the core: a connected frontseat link and its answers.

use drivers::frontseat::FrontseatEvent;
use drivers::sentence::Sentence;
use executive::ExecutiveCore;

/// The frontseat's answer at `t` for a vehicle at (`lat`, `lon`) with yaw `yaw` (rad, ENU) and
/// speed `speed_kn`: `$C` then `$OSI`.
pub fn frontseat_answer(
    t: f64,
    lat: f64,
    lon: f64,
    yaw: f64,
    speed_kn: f64,
) -> [FrontseatEvent; 2] {
    let compass = (90.0 - yaw.to_degrees()).rem_euclid(360.0);
    let osi = format!(
        "OSI,8080808F80,N,0,{lat:.7},{lon:.7},{speed_kn:.2},0.0,N,0.0,P0.0,0.00,backseat,0,{t:.3}"
    );
    let c = format!("C{compass:.1}P0.0R0.0T20.0D0.0");
    let (Ok(Sentence::Osi(osi)), Ok(Sentence::Compass(compass))) =
        (Sentence::parse_body(&osi), Sentence::parse_body(&c))
    else {
        panic!("bench sentences do not parse");
    };
    [
        FrontseatEvent::Compass { t, compass },
        FrontseatEvent::Osi { t, osi },
    ]
}

/// Tells `core` its frontseat link is up, as the client does on connecting: without it the
/// always-on safety envelope holds every period ("frontseat data stale").
pub fn connect(core: &mut ExecutiveCore) {
    let target = "bench".to_string();
    core.on_frontseat(0.0, &FrontseatEvent::Connected { t: 0.0, target });
}
