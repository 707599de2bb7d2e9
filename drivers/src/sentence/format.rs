//! Format: a typed [`Sentence`] into its canonical `$BODY*HH\r\n` line, one precision per field.

use std::fmt::Write as _;

use super::fields::*;
use super::*;

/// Signed decimal degrees -> (`ddmm.mmmmm`, hemisphere letter).
fn nmea_angle_text(
    deg: f64,
    degree_digits: usize,
    (positive, negative): (char, char),
) -> (String, char) {
    let magnitude = deg.abs();
    let mut whole = magnitude.trunc();
    let mut minutes_text = format!("{:08.5}", (magnitude - whole) * 60.0);
    // Rounding can carry into the next degree: 59.999996 -> "60.00000".
    if minutes_text.starts_with("60") {
        whole += 1.0;
        minutes_text = "00.00000".to_string();
    }
    let text = format!(
        "{:0width$}{minutes_text}",
        whole as u64,
        width = degree_digits
    );
    // What rounds to zero is written with the positive letter (it parses back as +0).
    let hemisphere = if deg < 0.0 && has_nonzero_digit(&text) {
        negative
    } else {
        positive
    };
    (text, hemisphere)
}

/// A heading in tenths of a degree, wrapped into [0, 360) after rounding: 359.96 is `0.0`.
fn heading_tenths(deg: f64) -> String {
    let tenths = (deg * 10.0).round().rem_euclid(3600.0);
    fixed(tenths / 10.0, 1)
}

impl Sentence {
    // The sentence table: one arm per sentence, long on purpose (issue 29 leaves it whole).
    /// The body (between `$` and `*`).
    pub fn body(&self) -> String {
        let mut b = String::new();
        match self {
            Sentence::Osd(o) => {
                b.push_str("OSD");
                for r in &o.requests {
                    b.push(',');
                    b.push_str(r.code());
                }
            }
            Sentence::Osi(o) => {
                let _ = write!(
                    b,
                    "OSI,{},{},{},{},{},{},{},{},{},P{}",
                    o.actuators.map(Actuators::to_hex).unwrap_or_default(),
                    o.mode.code(),
                    o.next_waypoint.map(|w| w.to_string()).unwrap_or_default(),
                    fixed_opt(o.lat_deg, 7),
                    fixed_opt(o.lon_deg, 7),
                    fixed_opt(o.speed_kn, 2),
                    fixed_opt(o.distance_to_next_m, 1),
                    o.error.code(),
                    fixed_opt(o.altimeter_ft, 1),
                    fixed_opt(o.park_time_s, 1),
                );
                if o.declination_deg.is_some() || !o.extra.is_empty() {
                    b.push(',');
                    b.push_str(&fixed_opt(o.declination_deg, 2));
                }
                push_fields(&mut b, &o.extra);
            }
            Sentence::Compass(c) => {
                let _ = write!(
                    b,
                    "C{}P{}R{}T{}D{}",
                    fixed(c.heading_deg, 1),
                    fixed(c.pitch_deg, 2),
                    fixed(c.roll_deg, 2),
                    fixed(c.temp_c, 1),
                    fixed(c.depth_ft, 1)
                );
            }
            Sentence::Opi(o) => {
                let _ = write!(
                    b,
                    "OPI,{},{},{},{},{},{},{},{}",
                    fixed(o.battery_percent, 1),
                    fixed(o.energy_wh, 1),
                    fixed(o.power_w, 1),
                    fixed(o.voltage_v, 2),
                    fixed(o.current_a, 2),
                    fixed(o.minutes, 0),
                    o.state.code(),
                    u8::from(o.leak)
                );
                push_fields(&mut b, &o.extra);
            }
            Sentence::Ack(a) => {
                let _ = write!(
                    b,
                    "ACK,{},{},{}",
                    a.command.code(),
                    a.status.code(),
                    a.error.code()
                );
                push_fields(&mut b, &a.extra);
            }
            Sentence::Oms(o) => {
                let _ = write!(
                    b,
                    "OMS,{},{},{},{},{}",
                    heading_tenths(o.heading_deg),
                    fixed(o.depth, 1),
                    fixed(o.max_pitch_deg, 1),
                    fixed(o.speed_kn, 1),
                    o.timeout_s
                );
            }
            Sentence::Omp(o) => {
                let _ = write!(b, "OMP,{},00,{}", o.actuators().to_hex(), o.timeout_s);
            }
            Sentence::Ojw(o) => {
                let _ = write!(b, "OJW,{}", o.waypoint);
            }
            Sentence::OmStart(o) => {
                let _ = write!(
                    b,
                    "OMSTART,{},{},{},{},{}",
                    u8::from(o.ignore_gps),
                    u8::from(o.ignore_sounder),
                    u8::from(o.ignore_pressure_cal),
                    o.mission_type.code(),
                    o.mission
                );
                if let Some(srp) = &o.srp {
                    b.push(',');
                    b.push_str(srp);
                }
            }
            Sentence::OmStop(o) => {
                let _ = write!(b, "OMSTOP,{}", o.code);
            }
            Sentence::Opos(o) => {
                let _ = write!(
                    b,
                    "OPOS,{},{},{},{},{}",
                    fixed(o.lat_deg, 7),
                    fixed(o.lon_deg, 7),
                    fixed(o.speed_kn, 2),
                    fixed_opt(o.conductivity, 2),
                    fixed_opt(o.temp_c, 2)
                );
            }
            Sentence::Gprmc(g) => {
                b.push_str("GPRMC,");
                if let Some(t) = g.time {
                    // 60.996 would round to "61.00" (no such second); abs() writes -0 as 0
                    let second = if t.second >= 60.995 {
                        60.99
                    } else {
                        t.second.abs()
                    };
                    let _ = write!(b, "{:02}{:02}{:05.2}", t.hour, t.minute, second);
                }
                b.push(',');
                b.push(if g.valid { 'A' } else { 'V' });
                for (deg, digits, letters) in
                    [(g.lat_deg, 2, ('N', 'S')), (g.lon_deg, 3, ('E', 'W'))]
                {
                    b.push(',');
                    if let Some(deg) = deg {
                        let (text, h) = nmea_angle_text(deg, digits, letters);
                        let _ = write!(b, "{text},{h}");
                    } else {
                        b.push(',');
                    }
                }
                let _ = write!(
                    b,
                    ",{},{},",
                    fixed_opt(g.speed_kn, 2),
                    fixed_opt(g.course_deg, 1)
                );
                if let Some(d) = g.date {
                    let _ = write!(b, "{:02}{:02}{:02}", d.day, d.month, d.year);
                }
                match g.magnetic_variation_deg {
                    Some(v) => {
                        let magnitude = fixed(v.abs(), 1);
                        let west = v < 0.0 && has_nonzero_digit(&magnitude);
                        let _ = write!(b, ",{magnitude},{}", if west { 'W' } else { 'E' });
                    }
                    None => b.push_str(",,"),
                }
                push_fields(&mut b, &g.extra);
            }
            Sentence::Raw(r) => b.push_str(&r.body),
        }
        b
    }

    /// The whole line: `$BODY*HH\r\n`.
    pub fn to_line(&self) -> String {
        frame(&self.body())
    }

    /// A short name for logs: `OSI`, `C`, or the raw sentence's address.
    pub fn name(&self) -> &str {
        match self {
            Sentence::Osd(_) => "OSD",
            Sentence::Osi(_) => "OSI",
            Sentence::Compass(_) => "C",
            Sentence::Opi(_) => "OPI",
            Sentence::Ack(_) => "ACK",
            Sentence::Oms(_) => "OMS",
            Sentence::Omp(_) => "OMP",
            Sentence::Ojw(_) => "OJW",
            Sentence::OmStart(_) => "OMSTART",
            Sentence::OmStop(_) => "OMSTOP",
            Sentence::Opos(_) => "OPOS",
            Sentence::Gprmc(_) => "GPRMC",
            Sentence::Raw(r) => r.address(),
        }
    }
}

impl std::str::FromStr for Sentence {
    type Err = SentenceError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Sentence::parse(s)
    }
}
