//! The replay tests' scenario on top of telemetry::testing (which writes the logs): a two-vehicle
//! mission around a target at the origin, and fixes through the stored origin's frame.
#![allow(dead_code)]

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
pub use telemetry::testing::*;
pub use telemetry::*;

/// A two-vehicle mission (R_des `radius`, Delta gamma_des `phase_offset`) around a target at the
/// origin.
pub fn config_toml(radius: f64, phase_offset: f64) -> String {
    format!(
        r#"name = "synthetic"
duration = 600.0
[control]
k_rho = 0.1
k_beta = 0.4
k_gamma = 0.5
v_nom = 0.56
v_min = 0.3
v_max = 0.8
dt = 0.5
[formation]
radius = {radius}
phase_offset = {phase_offset}
rho_o = 3.0
[[targets]]
points = [[0.0, 0.0]]
[[vehicles]]
id = 1
[[vehicles]]
id = 2
"#
    )
}

/// The ENU frame of the logs' stored origin.
pub fn frame() -> LocalFrame {
    LocalFrame::new(Geodetic::new(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)).unwrap()
}

/// A GPS fix record at ENU (x, y), valid at `t`.
pub fn fix(frame: &LocalFrame, t: f64, x: f64, y: f64) -> LocationFix {
    let g = frame.to_geodetic(&Enu { e: x, n: y, u: 0.0 });
    LocationFix::new(t, g.lat_deg, g.lon_deg, g.alt_m)
}

/// A GPS fix at ENU (x, y) through the stored origin, valid at `t` (for [`CircleRun::write`]).
pub fn fix_at(t: f64, x: f64, y: f64) -> LocationFix {
    fix(&frame(), t, x, y)
}
