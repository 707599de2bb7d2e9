//! Parse: a checksum-verified line into a typed [`Sentence`] (or a [`RawSentence`]).

use super::fields::*;
use super::*;

impl Sentence {
    /// Parses one line (`$BODY*hh`, trailing `\r\n` optional): checksum first, then fields.
    pub fn parse(line: &str) -> Result<Sentence, SentenceError> {
        Self::parse_with(line, ChecksumPolicy::Required)
    }

    /// [`Sentence::parse`] under a [`ChecksumPolicy`].
    pub fn parse_with(line: &str, policy: ChecksumPolicy) -> Result<Sentence, SentenceError> {
        let body = verify_with(line, policy)?;
        Self::parse_body(body)
    }

    /// Parses a line given as bytes (non-ASCII bytes are garbage).
    pub fn parse_bytes(line: &[u8]) -> Result<Sentence, SentenceError> {
        Self::parse_bytes_with(line, ChecksumPolicy::Required)
    }

    /// [`Sentence::parse_bytes`] under a [`ChecksumPolicy`].
    pub fn parse_bytes_with(
        line: &[u8],
        policy: ChecksumPolicy,
    ) -> Result<Sentence, SentenceError> {
        match std::str::from_utf8(line) {
            Ok(text) => Self::parse_with(text, policy),
            Err(_) => Err(SentenceError::Garbage {
                len: line.len(),
                text: String::from_utf8_lossy(line).escape_default().to_string(),
            }),
        }
    }

    /// Parses a body already checked (the text between `$` and `*`).
    pub fn parse_body(body: &str) -> Result<Sentence, SentenceError> {
        let (address, rest) = body.split_once(',').unwrap_or((body, ""));
        let has_fields = body.contains(',');
        let s = match address {
            "OSD" => Sentence::Osd(Osd {
                requests: if has_fields {
                    rest.split(',').map(DataRequest::from_code).collect()
                } else {
                    Vec::new()
                },
            }),
            "OSI" => Sentence::Osi(parse_osi(rest)?),
            "OPI" => Sentence::Opi(parse_opi(rest)?),
            "ACK" => Sentence::Ack(parse_ack(rest)?),
            "OMS" => Sentence::Oms(parse_oms(rest)?),
            "OMP" => Sentence::Omp(parse_omp(rest)?),
            "OJW" => {
                let f = Fields::new("OJW", rest, 1, Some(1))?;
                Sentence::Ojw(Ojw {
                    waypoint: f.int(0, "waypoint")?,
                })
            }
            "OMSTART" => Sentence::OmStart(parse_omstart(rest)?),
            "OMSTOP" => {
                let f = Fields::new("OMSTOP", rest, 1, Some(1))?;
                Sentence::OmStop(OmStop {
                    code: f.int(0, "code")?,
                })
            }
            "OPOS" => Sentence::Opos(parse_opos(rest)?),
            _ if is_rmc(address) => Sentence::Gprmc(parse_gprmc(rest)?),
            _ if is_compass(body) => Sentence::Compass(parse_compass(&body[1..])?),
            _ => Sentence::Raw(RawSentence {
                body: body.to_string(),
            }),
        };
        Ok(s)
    }
}

/// Any talker's recommended minimum: two letters and `RMC` (`GPRMC`, `GNRMC`, `GLRMC`).
fn is_rmc(address: &str) -> bool {
    address.len() == 5
        && address.ends_with("RMC")
        && address.bytes().take(2).all(|b| b.is_ascii_uppercase())
}

/// `$C` followed by a number (not some other talker whose address starts with C).
fn is_compass(body: &str) -> bool {
    let b = body.as_bytes();
    // `$Cnan...` and `$Cinf...` are a compass that sent no number: read as one, so counted.
    let not_a_number = body
        .get(1..4)
        .is_some_and(|w| w.eq_ignore_ascii_case("nan") || w.eq_ignore_ascii_case("inf"));
    b.first() == Some(&b'C')
        && (not_a_number
            || b.get(1)
                .is_some_and(|c| c.is_ascii_digit() || *c == b'-' || *c == b'.' || *c == b'+'))
        && !body.contains(',')
}

fn parse_compass(text: &str) -> Result<Compass, SentenceError> {
    // text is "<hdg>P<pitch>R<roll>T<temp>D<depth>"
    let mut values = [0.0; 5];
    let names = ["heading", "pitch", "roll", "temp", "depth"];
    let mut rest = text;
    for (i, next) in ["P", "R", "T", "D", ""].iter().enumerate() {
        let (value, after) = if next.is_empty() {
            (rest, "")
        } else {
            match rest.split_once(next) {
                Some(pair) => pair,
                None => {
                    return Err(SentenceError::FieldCount {
                        sentence: "C",
                        actual: i + 1,
                        min: 5,
                        max: Some(5),
                    })
                }
            }
        };
        values[i] = parse_f64("C", names[i], value)?;
        rest = after;
    }
    Ok(Compass {
        heading_deg: values[0],
        pitch_deg: values[1],
        roll_deg: values[2],
        temp_c: values[3],
        depth_ft: values[4],
    })
}

fn parse_osi(rest: &str) -> Result<Osi, SentenceError> {
    let f = Fields::new("OSI", rest, 10, None)?;
    // Each field on its own: one that does not read is unknown, the others are still used, and
    // it is named so the codec counts it.
    let unreadable = std::cell::RefCell::new(Vec::new());
    let read = |i: usize, name: &'static str| {
        let text = f.text(i);
        let value = parse_f64("OSI", name, text).ok();
        if value.is_none() && !text.is_empty() {
            unreadable.borrow_mut().push(name);
        }
        value
    };
    let number = |i: usize| read(i, OSI_NUMBERS[i]);
    let osi = Osi {
        actuators: Actuators::from_hex("OSI", "actuators", f.text(0)).ok(),
        mode: Mode::from_code(f.text(1)),
        next_waypoint: f.int(2, "next_waypoint").ok(),
        lat_deg: number(3).filter(|x| x.abs() <= 90.0),
        lon_deg: number(4).filter(|x| x.abs() <= 180.0),
        speed_kn: number(5),
        distance_to_next_m: number(6),
        error: SafetyError::from_code(f.text(7)),
        altimeter_ft: number(8),
        park_time_s: f
            .text(9)
            .strip_prefix('P')
            .and_then(|t| parse_f64("OSI", "park_time", t).ok()),
        declination_deg: if f.count() > 10 { number(10) } else { None },
        extra: f.rest(11),
        unreadable: Vec::new(),
    };
    let mut unreadable = unreadable.into_inner();
    // A latitude or longitude that reads but is off the globe is unreadable too.
    if osi.lat_deg.is_none() && !f.text(3).is_empty() && !unreadable.contains(&"lat") {
        unreadable.push("lat");
    }
    if osi.lon_deg.is_none() && !f.text(4).is_empty() && !unreadable.contains(&"lon") {
        unreadable.push("lon");
    }
    Ok(Osi { unreadable, ..osi })
}

/// The names of `$OSI`'s numeric fields, by index (empty: not a plain number).
const OSI_NUMBERS: [&str; 11] = [
    "",
    "",
    "",
    "lat",
    "lon",
    "speed",
    "distance_to_next",
    "",
    "altimeter",
    "",
    "declination",
];

fn parse_opi(rest: &str) -> Result<Opi, SentenceError> {
    let f = Fields::new("OPI", rest, 8, None)?;
    Ok(Opi {
        battery_percent: f.f64(0, "battery_percent")?,
        energy_wh: f.f64(1, "energy_wh")?,
        power_w: f.f64(2, "power_w")?,
        voltage_v: f.f64(3, "voltage_v")?,
        current_a: f.f64(4, "current_a")?,
        minutes: f.f64(5, "minutes")?,
        state: BatteryState::from_code(f.text(6)),
        leak: f.flag(7, "leak")?,
        extra: f.rest(8),
    })
}

fn parse_ack(rest: &str) -> Result<Ack, SentenceError> {
    let f = Fields::new("ACK", rest, 3, None)?;
    Ok(Ack {
        command: AckType::from_code(f.int(0, "type")?),
        status: AckStatus::from_code(f.int(1, "status")?),
        error: AckError::from_code(f.int(2, "error")?),
        extra: f.rest(3),
    })
}

fn parse_oms(rest: &str) -> Result<Oms, SentenceError> {
    let f = Fields::new("OMS", rest, 5, Some(5))?;
    Ok(Oms {
        heading_deg: f.f64(0, "heading")?,
        depth: f.f64(1, "depth")?,
        max_pitch_deg: f.f64(2, "max_pitch")?,
        speed_kn: f.f64(3, "speed")?,
        timeout_s: f.int(4, "timeout")?,
    })
}

fn parse_omp(rest: &str) -> Result<Omp, SentenceError> {
    let f = Fields::new("OMP", rest, 3, Some(3))?;
    let a = Actuators::from_hex("OMP", "actuators", f.text(0))?;
    if f.text(1) != "00" {
        return Err(SentenceError::BadField {
            sentence: "OMP",
            field: "reserved",
            text: f.text(1).to_string(),
        });
    }
    Ok(Omp::from_actuators(a, f.int(2, "timeout")?))
}

fn parse_omstart(rest: &str) -> Result<OmStart, SentenceError> {
    let f = Fields::new("OMSTART", rest, 5, Some(6))?;
    Ok(OmStart {
        ignore_gps: f.flag(0, "ignore_gps")?,
        ignore_sounder: f.flag(1, "ignore_sounder")?,
        ignore_pressure_cal: f.flag(2, "ignore_pressure_cal")?,
        mission_type: MissionType::from_code(f.int(3, "type")?),
        mission: f.text(4).to_string(),
        srp: (f.count() > 5).then(|| f.text(5).to_string()),
    })
}

fn parse_opos(rest: &str) -> Result<Opos, SentenceError> {
    let f = Fields::new("OPOS", rest, 5, Some(5))?;
    Ok(Opos {
        lat_deg: f.f64(0, "lat")?,
        lon_deg: f.f64(1, "lon")?,
        speed_kn: f.f64(2, "speed")?,
        conductivity: f.opt_f64(3, "conductivity")?,
        temp_c: f.opt_f64(4, "temp")?,
    })
}

fn parse_gprmc(rest: &str) -> Result<Gprmc, SentenceError> {
    let f = Fields::new("GPRMC", rest, 11, None)?;
    let time = match f.text(0) {
        "" => None,
        t => Some(parse_nmea_time(t)?),
    };
    let lat_deg = nmea_angle(&f, 2, 3, "lat", 2, ('N', 'S'))?;
    let lon_deg = nmea_angle(&f, 4, 5, "lon", 3, ('E', 'W'))?;
    let date = match f.text(8) {
        "" => None,
        t => Some(parse_nmea_date(t)?),
    };
    let magnetic_variation_deg = match (f.opt_f64(9, "magnetic_variation")?, f.text(10)) {
        (None, _) => None,
        (Some(v), "E") => Some(v),
        (Some(v), "W") => Some(-v),
        (Some(_), t) => {
            return Err(SentenceError::BadField {
                sentence: "GPRMC",
                field: "magnetic_variation_direction",
                text: t.to_string(),
            })
        }
    };
    Ok(Gprmc {
        time,
        valid: f.text(1) == "A",
        lat_deg,
        lon_deg,
        speed_kn: f.opt_f64(6, "speed")?,
        course_deg: f.opt_f64(7, "course")?,
        date,
        magnetic_variation_deg,
        extra: f.rest(11),
    })
}

fn parse_nmea_time(t: &str) -> Result<NmeaTime, SentenceError> {
    let bad = || SentenceError::BadField {
        sentence: "GPRMC",
        field: "time",
        text: t.to_string(),
    };
    if t.len() < 6 || !t.is_char_boundary(4) || !t[..4].bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let hour: u8 = t[0..2].parse().map_err(|_| bad())?;
    let minute: u8 = t[2..4].parse().map_err(|_| bad())?;
    let second = parse_f64("GPRMC", "time", &t[4..]).map_err(|_| bad())?;
    if hour > 23 || minute > 59 || !(0.0..61.0).contains(&second) {
        return Err(bad());
    }
    Ok(NmeaTime {
        hour,
        minute,
        second,
    })
}

fn parse_nmea_date(t: &str) -> Result<NmeaDate, SentenceError> {
    let bad = || SentenceError::BadField {
        sentence: "GPRMC",
        field: "date",
        text: t.to_string(),
    };
    if t.len() != 6 || !t.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let n = |i: usize| t[i..i + 2].parse::<u8>().map_err(|_| bad());
    Ok(NmeaDate {
        day: n(0)?,
        month: n(2)?,
        year: n(4)?,
    })
}

/// `ddmm.mmmm` + hemisphere letter -> signed decimal degrees.
fn nmea_angle(
    f: &Fields,
    value: usize,
    hemisphere: usize,
    field: &'static str,
    degree_digits: usize,
    (positive, negative): (char, char),
) -> Result<Option<f64>, SentenceError> {
    let text = f.text(value);
    if text.is_empty() {
        return Ok(None);
    }
    let bad = || SentenceError::BadNumber {
        sentence: "GPRMC",
        field,
        text: text.to_string(),
    };
    if text.len() < degree_digits + 2
        || !text.is_char_boundary(degree_digits)
        || !text[..degree_digits].bytes().all(|b| b.is_ascii_digit())
    {
        return Err(bad());
    }
    let degrees: f64 = text[..degree_digits].parse().map_err(|_| bad())?;
    let minutes = parse_f64("GPRMC", field, &text[degree_digits..]).map_err(|_| bad())?;
    if !(0.0..60.0).contains(&minutes) {
        return Err(bad());
    }
    let magnitude = degrees + minutes / 60.0;
    let limit = if degree_digits == 2 { 90.0 } else { 180.0 };
    if magnitude > limit {
        return Err(bad());
    }
    let h = f.text(hemisphere);
    if h.len() == 1 && h.starts_with(positive) {
        Ok(Some(magnitude))
    } else if h.len() == 1 && h.starts_with(negative) {
        Ok(Some(-magnitude))
    } else {
        Err(SentenceError::BadField {
            sentence: "GPRMC",
            field: if field == "lat" {
                "lat_hemisphere"
            } else {
                "lon_hemisphere"
            },
            text: h.to_string(),
        })
    }
}
