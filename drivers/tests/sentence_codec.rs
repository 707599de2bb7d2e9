//! Sentence parse/format and the framing codec: every sentence, every error class, round trips.

use bytes::BytesMut;
use drivers::codec::{Decoded, SentenceCodec};
use drivers::sentence::*;
use proptest::prelude::*;
use tokio_util::codec::{Decoder, Encoder};

fn decode_all(codec: &mut SentenceCodec, input: &[u8]) -> Vec<Decoded> {
    let mut buf = BytesMut::from(input);
    let mut out = Vec::new();
    while let Some(item) = codec.decode_eof(&mut buf).unwrap() {
        out.push(item);
        assert!(out.len() < 10_000, "decoder does not progress");
    }
    out
}

#[test]
fn known_good_lines_of_the_protocol_page() {
    let osd = Sentence::parse("$OSD,C,G,Y,S,D*3E").unwrap();
    assert_eq!(osd, Sentence::Osd(Osd::standard()));
    assert_eq!(osd.to_line(), "$OSD,C,G,Y,S,D*3E\r\n");

    let ack = Sentence::parse("$ACK,8,0,0*5D\r\n").unwrap();
    assert_eq!(
        ack,
        Sentence::Ack(Ack {
            command: AckType::Osd,
            status: AckStatus::Ok,
            error: AckError::None,
            extra: vec![],
        })
    );
    assert_eq!(ack.to_line(), "$ACK,8,0,0*5D\r\n");

    let stop = Sentence::parse("$OMSTOP,0*06").unwrap();
    assert_eq!(stop, Sentence::OmStop(OmStop { code: 0 }));
    assert_eq!(stop.to_line(), "$OMSTOP,0*06\r\n");

    let c = Sentence::parse("$C82.8P-3.89R-2.63T20.3D3.2*78").unwrap();
    assert_eq!(
        c,
        Sentence::Compass(Compass {
            heading_deg: 82.8,
            pitch_deg: -3.89,
            roll_deg: -2.63,
            temp_c: 20.3,
            depth_ft: 3.2,
        })
    );
    assert_eq!(c.to_line(), "$C82.8P-3.89R-2.63T20.3D3.2*78\r\n");
}

#[test]
fn checksum_is_xor_between_dollar_and_star_in_uppercase_hex() {
    assert_eq!(checksum("OSD,C,G,Y,S,D"), 0x3E);
    assert_eq!(frame("OMSTOP,0"), "$OMSTOP,0*06\r\n");
    // lowercase hex on input is accepted
    assert!(Sentence::parse("$C82.8P-3.89R-2.63T20.3D3.2*78").is_ok());
    let body = "OMP,8080808080,00,5";
    let sum = checksum(body);
    assert!(Sentence::parse(&format!("${body}*{sum:02x}")).is_ok());
}

#[test]
fn osi_with_eleven_fields_and_extras() {
    let body = "OSI,8080A0807F,M,3,43.1234567,-70.7654321,2.35,120.5,N,33.2,P12.0,-15.25,mission1.mis,600,x";
    let s = Sentence::parse(&frame(body)).unwrap();
    let Sentence::Osi(osi) = &s else {
        panic!("{s:?}")
    };
    assert_eq!(
        osi.actuators,
        Some(Actuators {
            pitch_left: 0xA0,
            motor: 0x7F,
            ..Actuators::NEUTRAL
        })
    );
    assert_eq!(osi.mode, Mode::ManualOverride);
    assert_eq!(osi.next_waypoint, Some(3));
    assert_eq!(osi.lat_deg, Some(43.1234567));
    assert_eq!(osi.lon_deg, Some(-70.7654321));
    assert_eq!(osi.speed_kn, Some(2.35));
    assert_eq!(osi.distance_to_next_m, Some(120.5));
    assert_eq!(osi.error, SafetyError::None);
    assert_eq!(osi.altimeter_ft, Some(33.2));
    assert_eq!(osi.park_time_s, Some(12.0));
    assert_eq!(osi.declination_deg, Some(-15.25));
    assert_eq!(osi.extra, vec!["mission1.mis", "600", "x"]);
    assert_eq!(s.to_line(), frame(body));
}

#[test]
fn osi_with_ten_fields_and_modes_and_errors() {
    let body = "OSI,8080808080,Mp,0,1.0,2.0,0.0,0.0,Sle,0.0,P0";
    let Sentence::Osi(osi) = Sentence::parse(&frame(body)).unwrap() else {
        panic!()
    };
    assert_eq!(osi.mode, Mode::ManualPark);
    assert_eq!(osi.error, SafetyError::Leak);
    assert_eq!(osi.declination_deg, None);
    assert!(osi.extra.is_empty());
    for (code, mode) in [
        ("N", Mode::Normal),
        ("S", Mode::Stopped),
        ("P", Mode::Park),
        ("A", Mode::Servo),
        ("W", Mode::Mission),
        ("Q", Mode::Unknown("Q".into())),
        ("W1", Mode::Unknown("W1".into())),
    ] {
        assert_eq!(Mode::from_code(code), mode);
        assert_eq!(mode.code(), code);
    }
    // manual park as PeRL (`Mp`) and as Goby and ACFR (`mP`) spell it; written as PeRL's
    for code in ["Mp", "mP", " mP"] {
        assert_eq!(Mode::from_code(code), Mode::ManualPark, "{code:?}");
    }
    assert_eq!(Mode::ManualPark.code(), "Mp");
    for code in [
        "Sop", "Stl", "Sfp", "Sed", "Sup", "Stf", "Srp", "Snd", "Snc", "Spw", "Sti",
    ] {
        let e = SafetyError::from_code(code);
        assert!(!matches!(e, SafetyError::Other(_)), "{code}");
        assert_eq!(e.code(), code);
    }
    assert_eq!(
        SafetyError::from_code("Sxx"),
        SafetyError::Other("Sxx".into())
    );
    // nine fields is too few
    let e = Sentence::parse(&frame("OSI,8080808080,N,0,1.0,2.0,0.0,0.0,N,0.0")).unwrap_err();
    assert_eq!(
        e,
        SentenceError::FieldCount {
            sentence: "OSI",
            actual: 9,
            min: 10,
            max: None
        }
    );
    assert_eq!(
        e.to_string(),
        "wrong field count for $OSI: got 9, expected at least 10"
    );
}

#[test]
fn every_typed_sentence_parses_its_fields() {
    let cases: Vec<(&str, Sentence)> = vec![
        (
            "OPI,87.5,512.0,35.2,15.10,-2.33,145,D,0",
            Sentence::Opi(Opi {
                battery_percent: 87.5,
                energy_wh: 512.0,
                power_w: 35.2,
                voltage_v: 15.1,
                current_a: -2.33,
                minutes: 145.0,
                state: BatteryState::Discharging,
                leak: false,
                extra: vec![],
            }),
        ),
        (
            "ACK,10,1,26",
            Sentence::Ack(Ack {
                command: AckType::Omp,
                status: AckStatus::Error,
                error: AckError::SafetyRule,
                extra: vec![],
            }),
        ),
        (
            "OMS,123.4,10.0,15.0,2.5,5",
            Sentence::Oms(Oms {
                heading_deg: 123.4,
                depth: 10.0,
                max_pitch_deg: 15.0,
                speed_kn: 2.5,
                timeout_s: 5,
            }),
        ),
        (
            "OMP,7F8180FFA0,00,10",
            Sentence::Omp(Omp {
                yaw_top: 0x7F,
                yaw_bottom: 0x81,
                pitch_left: 0x80,
                pitch_right: 0xFF,
                motor: 0xA0,
                timeout_s: 10,
            }),
        ),
        ("OJW,4", Sentence::Ojw(Ojw { waypoint: 4 })),
        (
            "OMSTART,0,1,0,0,park.mis",
            Sentence::OmStart(OmStart {
                ignore_gps: false,
                ignore_sounder: true,
                ignore_pressure_cal: false,
                mission_type: MissionType::Normal,
                mission: "park.mis".into(),
                srp: None,
            }),
        ),
        (
            "OMSTART,1,1,1,1,a.mis,b.srp",
            Sentence::OmStart(OmStart {
                ignore_gps: true,
                ignore_sounder: true,
                ignore_pressure_cal: true,
                mission_type: MissionType::Srp,
                mission: "a.mis".into(),
                srp: Some("b.srp".into()),
            }),
        ),
        (
            "OPOS,43.1000000,-70.2000000,2.00,35.10,12.50",
            Sentence::Opos(Opos {
                lat_deg: 43.1,
                lon_deg: -70.2,
                speed_kn: 2.0,
                conductivity: Some(35.1),
                temp_c: Some(12.5),
            }),
        ),
        (
            "HCHDG,101.1,,,7.1,W",
            Sentence::Raw(RawSentence {
                body: "HCHDG,101.1,,,7.1,W".into(),
            }),
        ),
    ];
    for (body, expected) in cases {
        let parsed = Sentence::parse(&frame(body)).unwrap_or_else(|e| panic!("{body}: {e}"));
        assert_eq!(parsed, expected, "{body}");
        assert_eq!(parsed.to_line(), frame(body), "{body}");
    }
}

#[test]
fn gprmc_standard_example() {
    let line = "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A";
    let Sentence::Gprmc(g) = Sentence::parse(line).unwrap() else {
        panic!()
    };
    assert_eq!(
        g.time,
        Some(NmeaTime {
            hour: 12,
            minute: 35,
            second: 19.0
        })
    );
    assert!(g.valid);
    assert!((g.lat_deg.unwrap() - (48.0 + 7.038 / 60.0)).abs() < 1e-12);
    assert!((g.lon_deg.unwrap() - (11.0 + 31.0 / 60.0)).abs() < 1e-12);
    assert_eq!(g.speed_kn, Some(22.4));
    assert_eq!(g.course_deg, Some(84.4));
    assert_eq!(
        g.date,
        Some(NmeaDate {
            day: 23,
            month: 3,
            year: 94
        })
    );
    assert_eq!(g.magnetic_variation_deg, Some(-3.1));
    // no fix: empty fields
    let empty = frame("GPRMC,,V,,,,,,,,,");
    let Sentence::Gprmc(g) = Sentence::parse(&empty).unwrap() else {
        panic!()
    };
    assert!(!g.valid && g.lat_deg.is_none() && g.time.is_none() && g.date.is_none());
    assert_eq!(Sentence::Gprmc(g).to_line(), empty);
}

#[test]
fn every_error_class_from_parse() {
    assert_eq!(
        Sentence::parse("$OSD,C,G,Y,S,D*3F").unwrap_err(),
        SentenceError::BadChecksum {
            expected: 0x3E,
            actual: 0x3F
        }
    );
    assert_eq!(
        Sentence::parse("$OSD,C,G,Y,S,D*3F")
            .unwrap_err()
            .to_string(),
        "bad checksum: computed 3E, line says 3F"
    );
    assert!(matches!(
        Sentence::parse("$OSD,C,G"),
        Err(SentenceError::MissingChecksum { .. })
    ));
    assert!(matches!(
        Sentence::parse("$OSD,C,G*Z1"),
        Err(SentenceError::MalformedChecksum { .. })
    ));
    assert!(matches!(
        Sentence::parse("OSD,C,G*00"),
        Err(SentenceError::Garbage { .. })
    ));
    assert!(matches!(
        Sentence::parse_bytes(b"$OS\xffD*00"),
        Err(SentenceError::Garbage { .. })
    ));
    assert_eq!(
        Sentence::parse(&frame("OMS,1,2,3,4")).unwrap_err(),
        SentenceError::FieldCount {
            sentence: "OMS",
            actual: 4,
            min: 5,
            max: Some(5)
        }
    );
    assert_eq!(
        Sentence::parse(&frame("OMS,1x,2,3,4,5")).unwrap_err(),
        SentenceError::BadNumber {
            sentence: "OMS",
            field: "heading",
            text: "1x".into()
        }
    );
    // Rust would parse these, the protocol has no such numbers
    for text in ["inf", "NaN", "1e5", ""] {
        let e = Sentence::parse(&frame(&format!("OPOS,{text},0,0,0,0"))).unwrap_err();
        assert!(
            matches!(e, SentenceError::BadNumber { field: "lat", .. }),
            "{text}: {e:?}"
        );
    }
    assert_eq!(
        Sentence::parse(&frame("OMP,80808080,00,5")).unwrap_err(),
        SentenceError::BadField {
            sentence: "OMP",
            field: "actuators",
            text: "80808080".into()
        }
    );
    // a bad $OSI field is unknown, not an error (Goby)
    let Ok(Sentence::Osi(osi)) = Sentence::parse(&frame("OSI,8080808080,N,0,1,2,0,0,N,0,12"))
    else {
        panic!()
    };
    assert_eq!(osi.park_time_s, None);
    assert!(matches!(
        Sentence::parse(&frame("C82.8P-3.89R-2.63")),
        Err(SentenceError::FieldCount { sentence: "C", .. })
    ));
    // unknown ACK codes are kept, not errors
    let Sentence::Ack(a) = Sentence::parse(&frame("ACK,99,0,77,x")).unwrap() else {
        panic!()
    };
    assert_eq!(a.command, AckType::Other(99));
    assert_eq!(a.error, AckError::Other(77));
    assert_eq!(a.extra, vec!["x"]);
}

#[test]
fn ack_codes_are_named() {
    for (n, t) in [
        (1, AckType::OmStop),
        (9, AckType::Oms),
        (10, AckType::Omp),
        (17, AckType::OFile),
    ] {
        assert_eq!(AckType::from_code(n), t);
        assert_eq!(t.code(), n);
    }
    for (n, e) in [
        (14, AckError::CompassStale),
        (15, AckError::GpsStale),
        (16, AckError::SounderStale),
        (18, AckError::BadOpos),
        (19, AckError::BadOjw),
        (20, AckError::BadOms),
        (21, AckError::BadOmp),
        (22, AckError::BadOpk),
        (26, AckError::SafetyRule),
        (45, AckError::MustBeRunning),
    ] {
        assert_eq!(AckError::from_code(n), e);
        assert_eq!(e.code(), n);
    }
}

#[test]
fn codec_resumes_after_every_error_class_and_counts_them() {
    let mut codec = SentenceCodec::with_max_line(64);
    let mut input = Vec::new();
    input.extend_from_slice(b"\x00\x01noise");
    input.extend_from_slice(b"$OSD,C,G,Y,S,D*3E\r\n");
    input.extend_from_slice(b"$OSD,C,G,Y,S,D*3F\r\n"); // bad checksum
    input.extend_from_slice(b"$OSD,C,G\r\n"); // missing checksum
    input.extend_from_slice(b"$OSD,C*ZZ\r\n"); // malformed checksum
    input.extend_from_slice(b"$ACK,8,0"); // partial: cut by the next '$'
    input.extend_from_slice(frame("OMS,1,2,3,4").as_bytes()); // field count
    input.extend_from_slice(frame("OMS,a,2,3,4,5").as_bytes()); // bad number
    input.extend_from_slice(frame("OJW,4").as_bytes());
    input.extend_from_slice(format!("${}\r\n", "X".repeat(200)).as_bytes()); // overlong
    input.extend_from_slice(frame("OMP,zz80808080,00,5").as_bytes()); // bad field
    input.extend_from_slice(b"$ACK,8,0,0*5D\r\n");
    input.extend_from_slice(b"$OMSTOP,0"); // partial at end of stream
    let items = decode_all(&mut codec, &input);
    let summary: Vec<String> = items
        .iter()
        .map(|d| match &d.result {
            Ok(s) => s.name().to_string(),
            Err(e) => format!("{:?}", e.class()),
        })
        .collect();
    assert_eq!(
        summary,
        [
            "Garbage",
            "OSD",
            "BadChecksum",
            "MissingChecksum",
            "MalformedChecksum",
            "Partial",
            "FieldCount",
            "BadNumber",
            "OJW",
            "Overlong",
            "BadField",
            "ACK",
            "Partial",
        ]
    );
    let c = codec.counters();
    assert_eq!(c.sentences, 3);
    for class in ErrorClass::ALL {
        let expected = if class == ErrorClass::Partial { 2 } else { 1 };
        assert_eq!(c.get(class), expected, "{class:?}");
    }
    assert_eq!(c.errors(), 10);
    assert_eq!(items[1].line, "$OSD,C,G,Y,S,D*3E");
}

#[test]
fn codec_waits_for_partial_input_and_handles_byte_by_byte_feeding() {
    let mut codec = SentenceCodec::new();
    let text = "$OSD,C,G,Y,S,D*3E\r\n$C82.8P-3.89R-2.63T20.3D3.2*78\r\n";
    let mut buf = BytesMut::new();
    let mut names = Vec::new();
    for b in text.bytes() {
        buf.extend_from_slice(&[b]);
        while let Some(d) = codec.decode(&mut buf).unwrap() {
            names.push(d.result.unwrap().name().to_string());
        }
    }
    assert_eq!(names, ["OSD", "C"]);
    assert_eq!(codec.counters().errors(), 0);
}

#[test]
fn overlong_line_fed_in_pieces_is_one_error_then_resumes() {
    let mut codec = SentenceCodec::with_max_line(32);
    let mut buf = BytesMut::new();
    let mut items = Vec::new();
    for chunk in [
        "$AAAAAAAAAAAAAAAAAAAAAA",
        "AAAAAAAAAAAAAAAAAAAAAAA",
        "AAAAAAAAA\r\n$OJW,4*",
        "4A\r\n",
    ] {
        buf.extend_from_slice(chunk.as_bytes());
        while let Some(d) = codec.decode(&mut buf).unwrap() {
            items.push(d);
        }
    }
    assert_eq!(items.len(), 2, "{items:?}");
    assert_eq!(
        items[0].result.as_ref().unwrap_err().class(),
        ErrorClass::Overlong
    );
    assert_eq!(items[1].result, Ok(Sentence::Ojw(Ojw { waypoint: 4 })));
    assert_eq!(checksum("OJW,4"), 0x4A);
}

#[test]
fn encoder_writes_lines() {
    let mut codec = SentenceCodec::new();
    let mut buf = BytesMut::new();
    codec
        .encode(Sentence::OmStop(OmStop { code: 0 }), &mut buf)
        .unwrap();
    codec
        .encode(&Sentence::Osd(Osd::standard()), &mut buf)
        .unwrap();
    codec.encode("garbage", &mut buf).unwrap();
    assert_eq!(&buf[..], b"$OMSTOP,0*06\r\n$OSD,C,G,Y,S,D*3E\r\ngarbage");
}

// ---------------------------------------------------------------------------------------------
// format-then-parse is identity, for values on each field's written precision

fn grid(decimals: u32, lo: i64, hi: i64) -> impl Strategy<Value = f64> {
    (lo..=hi).prop_map(move |i| i as f64 / 10f64.powi(decimals as i32))
}

fn text_field() -> impl Strategy<Value = String> {
    "[A-Za-z0-9._ -]{0,12}"
}

fn actuators() -> impl Strategy<Value = Actuators> {
    any::<[u8; 5]>().prop_map(|b| Actuators {
        yaw_top: b[0],
        yaw_bottom: b[1],
        pitch_left: b[2],
        pitch_right: b[3],
        motor: b[4],
    })
}

fn mode() -> impl Strategy<Value = Mode> {
    prop_oneof![
        Just(Mode::Normal),
        Just(Mode::Stopped),
        Just(Mode::Park),
        Just(Mode::ManualPark),
        Just(Mode::ManualOverride),
        Just(Mode::Servo),
        Just(Mode::Mission),
        "[B-LOQRT-VX-Z][a-z]{0,2}".prop_map(Mode::Unknown),
    ]
}

fn safety_error() -> impl Strategy<Value = SafetyError> {
    prop_oneof![
        Just(SafetyError::None),
        Just(SafetyError::Leak),
        Just(SafetyError::OverPitch),
        Just(SafetyError::StopForIridium),
        "X[a-z]{1,3}".prop_map(SafetyError::Other),
    ]
}

fn osi() -> impl Strategy<Value = Osi> {
    (
        (
            actuators(),
            mode(),
            -1i32..500,
            grid(7, -900_000_000, 900_000_000),
            grid(7, -1_800_000_000, 1_800_000_000),
        ),
        (
            grid(2, 0, 1000),
            grid(1, 0, 100_000),
            safety_error(),
            grid(1, 0, 3000),
            grid(1, 0, 100_000),
        ),
        (
            proptest::option::of(grid(2, -9000, 9000)),
            proptest::collection::vec(text_field(), 0..4),
        ),
    )
        .prop_map(
            |((a, mode, wp, lat, lon), (speed, dist, error, alt, park), (decl, extra))| {
                // extras need field 11 present to be written
                let decl = if extra.is_empty() {
                    decl
                } else {
                    Some(decl.unwrap_or(0.0))
                };
                Osi {
                    actuators: Some(a),
                    mode,
                    next_waypoint: Some(wp),
                    lat_deg: Some(lat),
                    lon_deg: Some(lon),
                    speed_kn: Some(speed),
                    distance_to_next_m: Some(dist),
                    error,
                    altimeter_ft: Some(alt),
                    park_time_s: Some(park),
                    declination_deg: decl,
                    extra,
                    unreadable: Vec::new(),
                }
            },
        )
}

fn gprmc() -> impl Strategy<Value = Gprmc> {
    let angle = |max_deg: i64| {
        (0..max_deg, 0i64..6_000_000, any::<bool>()).prop_map(|(d, m, neg)| {
            let v = d as f64 + (m as f64 / 1e5) / 60.0;
            if neg && v != 0.0 {
                -v
            } else {
                v
            }
        })
    };
    (
        proptest::option::of(
            (0u8..24, 0u8..60, 0i64..6000).prop_map(|(hour, minute, cs)| NmeaTime {
                hour,
                minute,
                second: cs as f64 / 100.0,
            }),
        ),
        any::<bool>(),
        proptest::option::of(angle(90)),
        proptest::option::of(angle(180)),
        (
            proptest::option::of(grid(2, 0, 10_000)),
            proptest::option::of(grid(1, 0, 3599)),
        ),
        proptest::option::of(
            (1u8..32, 1u8..13, 0u8..100).prop_map(|(day, month, year)| NmeaDate {
                day,
                month,
                year,
            }),
        ),
        proptest::option::of(grid(1, -300, 300)),
        proptest::collection::vec("[A-Z]{0,2}", 0..2),
    )
        .prop_map(
            |(time, valid, lat, lon, (speed, course), date, var, extra)| Gprmc {
                time,
                valid,
                lat_deg: lat,
                lon_deg: lon,
                speed_kn: speed,
                course_deg: course,
                date,
                magnetic_variation_deg: var,
                extra,
            },
        )
}

fn sentence() -> impl Strategy<Value = Sentence> {
    prop_oneof![
        proptest::collection::vec("[A-Z]?", 0..8).prop_map(|r| Sentence::Osd(Osd {
            requests: r.iter().map(|c| DataRequest::from_code(c)).collect()
        })),
        osi().prop_map(Sentence::Osi),
        (
            grid(1, 0, 3599),
            grid(2, -9000, 9000),
            grid(2, -18000, 18000),
            grid(1, -50, 400),
            grid(1, 0, 5000)
        )
            .prop_map(|(h, p, r, t, d)| Sentence::Compass(Compass {
                heading_deg: h,
                pitch_deg: p,
                roll_deg: r,
                temp_c: t,
                depth_ft: d
            })),
        (
            (
                grid(1, 0, 1000),
                grid(1, 0, 20000),
                grid(1, 0, 5000),
                grid(2, 0, 3000),
                grid(2, -2000, 2000)
            ),
            (
                grid(0, 0, 10000),
                prop_oneof![
                    Just(BatteryState::Charging),
                    Just(BatteryState::Discharging),
                    Just(BatteryState::Fault)
                ],
                any::<bool>()
            ),
            proptest::collection::vec(text_field(), 0..3)
        )
            .prop_map(
                |((pc, wh, w, v, a), (min, state, leak), extra)| Sentence::Opi(Opi {
                    battery_percent: pc,
                    energy_wh: wh,
                    power_w: w,
                    voltage_v: v,
                    current_a: a,
                    minutes: min,
                    state,
                    leak,
                    extra
                })
            ),
        (
            any::<u16>(),
            0u16..3,
            any::<u16>(),
            proptest::collection::vec(text_field(), 0..3)
        )
            .prop_map(|(t, s, e, extra)| {
                Sentence::Ack(Ack {
                    command: AckType::from_code(t),
                    status: AckStatus::from_code(s),
                    error: AckError::from_code(e),
                    extra,
                })
            }),
        (
            grid(1, 0, 3599),
            grid(1, 0, 5000),
            grid(1, 0, 900),
            grid(1, 0, 100),
            0u32..200
        )
            .prop_map(|(h, d, p, s, t)| {
                Sentence::Oms(Oms {
                    heading_deg: h,
                    depth: d,
                    max_pitch_deg: p,
                    speed_kn: s,
                    timeout_s: t,
                })
            }),
        (actuators(), 0u32..=120).prop_map(|(a, t)| Sentence::Omp(Omp::from_actuators(a, t))),
        any::<u32>().prop_map(|w| Sentence::Ojw(Ojw { waypoint: w })),
        (
            any::<[bool; 3]>(),
            0u16..3,
            "[a-z0-9_.]{1,12}",
            proptest::option::of("[a-z0-9_.]{0,12}")
        )
            .prop_map(|(f, t, mission, srp)| Sentence::OmStart(OmStart {
                ignore_gps: f[0],
                ignore_sounder: f[1],
                ignore_pressure_cal: f[2],
                mission_type: MissionType::from_code(t),
                mission,
                srp
            })),
        any::<u32>().prop_map(|code| Sentence::OmStop(OmStop { code })),
        (
            grid(7, -900_000_000, 900_000_000),
            grid(7, -1_800_000_000, 1_800_000_000),
            grid(2, 0, 1000),
            proptest::option::of(grid(2, 0, 7000)),
            proptest::option::of(grid(2, -200, 4000))
        )
            .prop_map(|(lat, lon, s, c, t)| Sentence::Opos(Opos {
                lat_deg: lat,
                lon_deg: lon,
                speed_kn: s,
                conductivity: c,
                temp_c: t
            })),
        gprmc().prop_map(Sentence::Gprmc),
        "[A-Z]{5}(,[A-Za-z0-9.]{0,6}){0,6}"
            .prop_filter("..RMC is a GPS fix", |b| !b[2..5].starts_with("RMC"))
            .prop_map(|body| Sentence::Raw(RawSentence { body })),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn format_then_parse_is_identity(s in sentence()) {
        let line = s.to_line();
        let parsed = Sentence::parse(&line);
        prop_assert_eq!(parsed.as_ref(), Ok(&s), "line {:?}", line);
        // and the codec gives the same
        let mut codec = SentenceCodec::with_max_line(512);
        let items = decode_all(&mut codec, line.as_bytes());
        prop_assert_eq!(items.len(), 1);
        prop_assert_eq!(items[0].result.as_ref(), Ok(&s));
    }

    #[test]
    fn decoder_never_panics_and_always_progresses(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let mut codec = SentenceCodec::with_max_line(64);
        let items = decode_all(&mut codec, &bytes);
        let c = codec.counters();
        prop_assert_eq!(items.len() as u64, c.sentences + c.refused_lines());
    }

    #[test]
    fn a_good_line_after_any_noise_is_found(noise in proptest::collection::vec(any::<u8>().prop_filter("no $", |b| *b != b'$'), 0..300)) {
        let mut codec = SentenceCodec::with_max_line(64);
        let mut input = noise.clone();
        input.extend_from_slice(b"$ACK,8,0,0*5D\r\n");
        let items = decode_all(&mut codec, &input);
        let last = items.last().unwrap();
        prop_assert!(matches!(last.result, Ok(Sentence::Ack(_))), "{:?}", items);
    }
}

#[test]
fn gprmc_edges_stay_canonical() {
    // a leap second close to its end does not round to "61.00"
    let Sentence::Gprmc(g) = Sentence::parse(&frame("GPRMC,235960.999,A,,,,,,,,,")).unwrap() else {
        panic!()
    };
    assert_eq!(g.time.unwrap().second, 60.999);
    let line = Sentence::Gprmc(g).to_line();
    assert!(line.starts_with("$GPRMC,235960.99,A,"), "{line}");
    assert!(Sentence::parse(&line).is_ok());
    // minutes that round up carry into the degrees
    let Sentence::Gprmc(g) = Sentence::parse(&frame("GPRMC,,A,4759.9999999,S,,,,,,,")).unwrap()
    else {
        panic!()
    };
    let line = Sentence::Gprmc(g).to_line();
    assert!(line.starts_with("$GPRMC,,A,4800.00000,S,"), "{line}");
    // latitudes past the pole are not numbers a GPS sends
    assert!(matches!(
        Sentence::parse(&frame("GPRMC,,A,9100.000,N,,,,,,,")),
        Err(SentenceError::BadNumber { field: "lat", .. })
    ));
    assert!(matches!(
        Sentence::parse(&frame("GPRMC,,A,,,18100.000,E,,,,,")),
        Err(SentenceError::BadNumber { field: "lon", .. })
    ));
}

#[test]
fn values_that_round_to_zero_take_the_positive_letter() {
    // found by the fuzzer: "0.01,W" wrote "0.0,W", which parses as -0 and then writes "0.0,E"
    let Sentence::Gprmc(g) =
        Sentence::parse(&frame("GPRMC,,A,0000.000001,S,00000.000001,W,,,,0.01,W")).unwrap()
    else {
        panic!()
    };
    assert!(
        g.lat_deg.unwrap() < 0.0
            && g.lon_deg.unwrap() < 0.0
            && g.magnetic_variation_deg.unwrap() < 0.0
    );
    let line = Sentence::Gprmc(g).to_line();
    assert_eq!(line, frame("GPRMC,,A,0000.00000,N,00000.00000,E,,,,0.0,E"));
    assert_eq!(Sentence::parse(&line).unwrap().to_line(), line);
}

#[test]
fn negative_zero_seconds_are_written_as_zero() {
    let Sentence::Gprmc(g) = Sentence::parse(&frame("GPRMC,1235-0,A,,,,,,,,,")).unwrap() else {
        panic!()
    };
    assert!(Sentence::Gprmc(g)
        .to_line()
        .starts_with("$GPRMC,123500.00,A"));
}

// ---------------------------------------------------------------------------------------------
// The Iver2 as the public drivers read it (issue 12)

fn oms_line(heading_deg: f64, speed_kn: f64) -> String {
    Sentence::Oms(Oms {
        heading_deg,
        depth: 2.04,
        max_pitch_deg: 15.0,
        speed_kn,
        timeout_s: 5,
    })
    .to_line()
}

#[test]
fn oms_numbers_go_out_in_tenths_and_the_heading_never_reads_360() {
    assert_eq!(oms_line(359.96, 2.345), frame("OMS,0.0,2.0,15.0,2.3,5"));
    assert_eq!(oms_line(359.94, 2.0), frame("OMS,359.9,2.0,15.0,2.0,5"));
    assert_eq!(oms_line(-0.02, 2.0), frame("OMS,0.0,2.0,15.0,2.0,5"));
    assert_eq!(oms_line(720.04, 2.0), frame("OMS,0.0,2.0,15.0,2.0,5"));
}

#[test]
fn remote_helm_version_5_puts_oms_depth_in_metres() {
    assert_eq!(DepthUnit::of_version(4), DepthUnit::Feet);
    assert_eq!(DepthUnit::of_version(5), DepthUnit::Metres);
    assert_eq!(DepthUnit::of_version(6), DepthUnit::Metres);
    assert!((DepthUnit::Feet.from_metres(3.048) - 10.0).abs() < 1e-9);
    assert_eq!(DepthUnit::Metres.from_metres(3.0), 3.0);
}

#[test]
fn one_bad_osi_field_is_unknown_and_the_rest_is_used() {
    // blank altimeter, garbled speed and fin bytes: mode, error and position still read
    let body = "OSI,80ZZ808080,A,2,43.1000000,-70.2000000,2.x,0.0,Sle,,P0.0,-15.00";
    let Ok(Sentence::Osi(osi)) = Sentence::parse(&frame(body)) else {
        panic!("{:?}", Sentence::parse(&frame(body)))
    };
    assert_eq!(osi.mode, Mode::Servo);
    assert_eq!(osi.error, SafetyError::Leak);
    assert_eq!((osi.lat_deg, osi.lon_deg), (Some(43.1), Some(-70.2)));
    assert_eq!(
        (osi.altimeter_ft, osi.speed_kn, osi.actuators),
        (None, None, None)
    );
    assert_eq!(osi.declination_deg, Some(-15.0));
}

#[test]
fn osi_fields_14_and_15_are_true_heading_and_depth() {
    let body = "OSI,8080808080,W,2,43.1,-70.2,2.0,10.0,N,12.0,P0.0,-15.00,m.mis,600,271.5,3.2,0";
    let Ok(Sentence::Osi(osi)) = Sentence::parse(&frame(body)) else {
        panic!()
    };
    assert_eq!(osi.true_heading_deg(), Some(271.5));
    assert_eq!(osi.depth_ft(), Some(3.2));
    assert_eq!(osi.sim_clock_s(), None);
}

#[test]
fn any_rmc_talker_is_a_gps_fix() {
    let body = "GNRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W";
    assert!(matches!(
        Sentence::parse(&frame(body)),
        Ok(Sentence::Gprmc(Gprmc { valid: true, .. }))
    ));
    assert!(matches!(
        Sentence::parse(&frame("GLRMC,,V,,,,,,,,,")),
        Ok(Sentence::Gprmc(_))
    ));
}

#[test]
fn lines_without_a_checksum_are_a_setting() {
    let line = "$OSD,C,G,Y,S,D\r\n";
    assert!(matches!(
        Sentence::parse(line),
        Err(SentenceError::MissingChecksum { .. })
    ));
    assert!(matches!(
        Sentence::parse_with(line, ChecksumPolicy::AcceptMissing),
        Ok(Sentence::Osd(_))
    ));
    // a present checksum is still checked
    assert!(Sentence::parse_with("$OSD,C,G,Y,S,D*3F", ChecksumPolicy::AcceptMissing).is_err());
    let mut codec = SentenceCodec::new();
    codec.set_checksum_policy(ChecksumPolicy::AcceptMissing);
    let items = decode_all(&mut codec, b"$C82.8P-3.89R-2.63T20.3D3.2\r\n");
    assert!(
        matches!(items[0].result, Ok(Sentence::Compass(_))),
        "{items:?}"
    );
}

#[test]
fn the_line_limit_fits_the_longest_real_osi() {
    // an Iver3 $OSI: 22 fields, a long mission path
    let mission = format!(
        "C:\\Iver\\Missions\\{}.mis",
        "survey_lake_transect_north_".repeat(8)
    );
    let body = format!(
        "OSI,8080808080,W,12,43.1234567,-70.7654321,2.35,120.5,N,33.2,P0.0,-15.25,{mission},\
         3600,271.5,3.2,0,1,2,3,4,5,6"
    );
    assert!(body.len() > 300, "{}", body.len());
    let mut codec = SentenceCodec::new();
    let items = decode_all(&mut codec, frame(&body).as_bytes());
    assert!(matches!(items[0].result, Ok(Sentence::Osi(_))), "{items:?}");
}

#[test]
fn opi_f_is_a_battery_fault() {
    let Ok(Sentence::Opi(opi)) = Sentence::parse(&frame("OPI,50.0,300.0,40.0,26.00,-1.50,120,F,0"))
    else {
        panic!()
    };
    assert_eq!(opi.state, BatteryState::Fault);
}

#[test]
fn opos_with_empty_conductivity_and_temperature() {
    let body = "OPOS,43.1000000,-70.2000000,2.00,,";
    let s = Sentence::parse(&frame(body)).unwrap();
    assert_eq!(
        s,
        Sentence::Opos(Opos {
            lat_deg: 43.1,
            lon_deg: -70.2,
            speed_kn: 2.0,
            conductivity: None,
            temp_c: None
        })
    );
    assert_eq!(s.to_line(), frame(body));
}

/// A 100 kB run of garbage from the frontseat is counted whole but shown elided: its two ends
/// and the count of bytes left out, never the whole line in a log or an error.
#[test]
fn a_long_garbage_run_is_shown_elided_with_its_length() {
    let mut codec = SentenceCodec::new();
    let mut buf = BytesMut::from(format!("{}\r\n$OSD,C,G*00\r\n", "z".repeat(100_000)).as_bytes());
    let first: Decoded = codec.decode(&mut buf).unwrap().expect("the garbage");
    let err = first.result.unwrap_err();
    assert!(
        matches!(err, SentenceError::Garbage { len: 100_000, .. }),
        "{err:?}"
    );
    let shown = err.to_string();
    assert!(
        shown.starts_with("garbage: 100000 bytes that are not a sentence: \"zzz")
            && shown.contains("bytes elided ...]")
            && shown.len() < 300,
        "{} bytes: {}",
        shown.len(),
        &shown[..shown.len().min(300)]
    );
}

/// A compass that sends `nan` or `inf`, and an `$OSI` whose latitude is NaN or longitude
/// infinite, are counted as bad numbers (71,000 of them once went uncounted in a flood): the
/// `$C` is refused whole, the `$OSI` is used without its unreadable fields.
#[test]
fn not_a_number_in_a_compass_or_an_osi_is_counted() {
    let mut codec = SentenceCodec::new();
    let mut input = Vec::new();
    for c in [
        "CnanP0.0R0.0T20.0D0.0",
        "CinfP0.0R0.0T20.0D0.0",
        "C-INFP0.0R0.0T20.0D0.0",
    ] {
        input.extend_from_slice(frame(c).as_bytes());
    }
    input.extend_from_slice(
        frame("OSI,8080808080,N,0,NaN,-74.6336000,0.00,0.0,N,0.0,P0.0,-12.50").as_bytes(),
    );
    input.extend_from_slice(
        frame("OSI,8080808080,N,0,40.3378000,inf,0.00,0.0,N,0.0,P0.0,-12.50").as_bytes(),
    );
    let items = decode_all(&mut codec, &input);
    assert_eq!(items.len(), 5);
    for item in &items[..2] {
        assert!(
            matches!(
                &item.result,
                Err(SentenceError::BadNumber {
                    field: "heading",
                    ..
                })
            ),
            "{item:?}"
        );
    }
    let osi = |i: usize| match &items[i].result {
        Ok(Sentence::Osi(o)) => o.clone(),
        other => panic!("{other:?}"),
    };
    assert_eq!((osi(3).lat_deg, osi(3).lon_deg), (None, Some(-74.6336)));
    assert_eq!(osi(3).unreadable, ["lat"]);
    assert_eq!(
        (osi(4).lat_deg, osi(4).unreadable.clone()),
        (Some(40.3378), vec!["lon"])
    );
    // "-INF" starts with a sign: a compass, and a bad number too.
    assert_eq!(codec.counters().bad_number, 5, "{:?}", codec.counters());
}
