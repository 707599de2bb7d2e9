//! The serial line's budget: the highest control rate a 19200-baud line carries with its `$OSD`
//! answers. Bytes per control period are counted from the lines our own formatters write (the
//! commands out; the simulator's answers in, a `$OSI` as long as a real Iver3's also shown), at
//! 10 bits per byte (8N1: start, 8 data, stop). Prints `bench-figure:` lines for `bench/run`.

use drivers::sentence::{
    Ack, AckError, AckStatus, AckType, Actuators, Compass, Gprmc, Mode, NmeaDate, NmeaTime, Omp,
    Oms, Osd, Osi, SafetyError, Sentence,
};

const BAUD: f64 = 19200.0;
const BITS_PER_BYTE: f64 = 10.0;

fn len(s: &Sentence) -> usize {
    s.to_line().len()
}

fn ack(command: AckType) -> Sentence {
    Sentence::Ack(Ack {
        command,
        status: AckStatus::Ok,
        error: AckError::None,
        extra: vec![],
    })
}

fn osi(extra: Vec<String>) -> Sentence {
    Sentence::Osi(Osi {
        actuators: Some(Actuators::NEUTRAL),
        mode: Mode::ManualOverride,
        next_waypoint: Some(1),
        lat_deg: Some(-33.8912345),
        lon_deg: Some(151.1912345),
        speed_kn: Some(2.43),
        distance_to_next_m: Some(120.5),
        error: SafetyError::None,
        altimeter_ft: Some(33.2),
        park_time_s: Some(0.0),
        declination_deg: Some(12.5),
        extra,
        unreadable: Vec::new(),
    })
}

fn main() {
    let omp = Sentence::Omp(Omp::from_actuators(Actuators::NEUTRAL, 5));
    let oms = Sentence::Oms(Oms {
        heading_deg: 271.5,
        depth: 2.0,
        max_pitch_deg: 20.0,
        speed_kn: 2.4,
        timeout_s: 5,
    });
    let osd = Sentence::Osd(Osd::standard());
    let compass = Sentence::Compass(Compass {
        heading_deg: 259.3,
        pitch_deg: -3.89,
        roll_deg: -2.63,
        temp_c: 20.3,
        depth_ft: 3.2,
    });
    let gprmc = Sentence::Gprmc(Gprmc {
        time: Some(NmeaTime {
            hour: 12,
            minute: 35,
            second: 19.25,
        }),
        valid: true,
        lat_deg: Some(-33.8912345),
        lon_deg: Some(151.1912345),
        speed_kn: Some(2.43),
        course_deg: Some(271.5),
        date: Some(NmeaDate {
            day: 23,
            month: 3,
            year: 26,
        }),
        magnetic_variation_deg: None,
        extra: vec![],
    });
    let sim_osi = osi(["backseat", "0", "271.5", "0.0", "", "1234.567"]
        .map(String::from)
        .to_vec());
    let iver3_osi = osi([
        "C:\\Missions\\lake_survey_transect_north.mis",
        "3600",
        "271.5",
        "3.2",
        "0",
        "0",
        "0.0",
        "0.0",
        "0",
        "0",
        "N",
    ]
    .map(String::from)
    .to_vec());
    let line_rate = BAUD / BITS_PER_BYTE; // bytes/s each way (full duplex)
    for (osi_name, osi) in [
        ("simulator $OSI", &sim_osi),
        ("22-field Iver3 $OSI", &iver3_osi),
    ] {
        for (name, command, ack_type) in
            [("$OMP", &omp, AckType::Omp), ("$OMS", &oms, AckType::Oms)]
        {
            let out = len(command) + len(&osd);
            let answers = len(osi) + len(&compass) + len(&gprmc) + len(&ack(AckType::Osd));
            let inbound = answers + len(&ack(ack_type));
            let busier = out.max(inbound) as f64;
            let duplex_hz = line_rate / busier;
            let shared_hz = line_rate / (out + inbound) as f64;
            println!(
                "bench-figure: serial 19200 8N1, {name} + $OSD out / {osi_name}, $C, $GPRMC, 2 $ACK in | \
                 {out} B out, {inbound} B in per period: max {duplex_hz:.1} Hz (dt >= {:.0} ms); \
                 {shared_hz:.1} Hz if both directions shared one wire",
                1e3 / duplex_hz
            );
        }
    }
}
