//! The acoustic receiver's `$CRDET` line: round trips, every error class, the codec's resumption
//! and counting, and a proptest that nothing panics.

use bytes::BytesMut;
use drivers::receiver::{
    check_receiver_invariants, CircumFormat, RawDetection, ReceivedLine, ReceiverCodec,
    ReceiverError, ReceiverErrorClass, ReceiverFormat,
};
use drivers::sentence::{frame, NmeaDate, NmeaTime, SentenceError};
use proptest::prelude::*;
use tokio_util::codec::{Decoder, Encoder};

fn detection() -> RawDetection {
    RawDetection {
        time: NmeaTime {
            hour: 14,
            minute: 15,
            second: 3.25,
        },
        date: NmeaDate {
            day: 2,
            month: 3,
            year: 26,
        },
        tag: 4711,
        bearing_deg: 120.0,
        range_m: Some(38.4),
        snr_db: Some(21.5),
    }
}

fn decode_all<F: ReceiverFormat>(codec: &mut ReceiverCodec<F>, input: &[u8]) -> Vec<ReceivedLine> {
    let mut buf = BytesMut::from(input);
    let mut out = Vec::new();
    while let Some(d) = codec.decode(&mut buf).unwrap() {
        out.push(d);
    }
    while let Some(d) = codec.decode_eof(&mut buf).unwrap() {
        out.push(d);
    }
    out
}

#[test]
fn the_module_doc_examples_parse() {
    let full = "$CRDET,141503.25,020326,4711,120.0,38.4,21.5*4D\r\n";
    assert_eq!(CircumFormat.parse(full), Ok(detection()));
    assert_eq!(CircumFormat.format(&detection()), full);
    let bare = CircumFormat
        .parse("$CRDET,141505.31,020326,4711,90.0,,*7D")
        .unwrap();
    assert_eq!(bare.range_m, None);
    assert_eq!(bare.snr_db, None);
    assert_eq!(bare.bearing_deg, 90.0);
    assert!((bare.bearing_rad() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert_eq!(
        bare.time.seconds_of_day(),
        14.0 * 3600.0 + 15.0 * 60.0 + 5.31
    );
}

#[test]
fn the_edges_of_each_field_round_trip() {
    for (bearing, range, snr, second) in [
        (0.0, Some(0.0), Some(-100.0), 0.0),
        (180.0, Some(100_000.0), Some(200.0), 60.99),
        (0.1, None, Some(0.0), 59.5),
        (179.9, Some(0.1), None, 9.09),
    ] {
        let d = RawDetection {
            bearing_deg: bearing,
            range_m: range,
            snr_db: snr,
            time: NmeaTime {
                hour: 23,
                minute: 59,
                second,
            },
            tag: u32::MAX,
            ..detection()
        };
        let line = CircumFormat.format(&d);
        assert_eq!(CircumFormat.parse(&line), Ok(d), "{line}");
    }
    // integer seconds and numbers without decimals are read too
    let body = "CRDET,000000,311299,0,45,12,-3";
    let d = CircumFormat.parse(&frame(body)).unwrap();
    assert_eq!(
        (d.bearing_deg, d.range_m, d.snr_db, d.tag),
        (45.0, Some(12.0), Some(-3.0), 0)
    );
}

fn class(line: &str) -> ReceiverErrorClass {
    CircumFormat.parse(line).unwrap_err().class()
}

#[test]
fn every_error_class_from_parse() {
    use ReceiverErrorClass as C;
    let f = |body: &str| frame(body);
    assert_eq!(class("CRDET,141503.25,020326,4711,120.0,,*00"), C::Garbage);
    assert_eq!(
        class("$CRDET,141503.25,020326,4711,120.0,,"),
        C::MissingChecksum
    );
    assert_eq!(
        class("$CRDET,141503.25,020326,4711,120.0,,*G1"),
        C::MalformedChecksum
    );
    assert_eq!(
        class("$CRDET,141503.25,020326,4711,120.0,,*00"),
        C::BadChecksum
    );
    assert_eq!(class(&f("OSI,1,2")), C::UnknownSentence);
    assert_eq!(
        class(&f("CRDET,141503.25,020326,4711,120.0,")),
        C::FieldCount
    );
    assert_eq!(
        class(&f("CRDET,141503.25,020326,4711,120.0,,,")),
        C::FieldCount
    );
    assert_eq!(
        class(&f("CRDET,141503.25,020326,47x1,120.0,,")),
        C::BadNumber
    );
    assert_eq!(
        class(&f("CRDET,141503.25,020326,4294967296,120.0,,")),
        C::BadNumber
    );
    assert_eq!(class(&f("CRDET,141503.25,020326,1,inf,,")), C::BadNumber);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,NaN,,")), C::BadNumber);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,1e2,,")), C::BadNumber);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,12.25,,")), C::BadNumber);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,12.,,")), C::BadNumber);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,12,x,")), C::BadNumber);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,12,,--1")), C::BadNumber);
    assert_eq!(class(&f("CRDET,146003.25,020326,1,12,,")), C::BadField);
    assert_eq!(class(&f("CRDET,141503.253,020326,1,12,,")), C::BadField);
    assert_eq!(class(&f("CRDET,14150.25,020326,1,12,,")), C::BadField);
    assert_eq!(class(&f("CRDET,141503.25,320326,1,12,,")), C::BadField);
    assert_eq!(class(&f("CRDET,141503.25,02032,1,12,,")), C::BadField);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,180.1,,")), C::OutOfRange);
    assert_eq!(class(&f("CRDET,141503.25,020326,1,-0.5,,")), C::OutOfRange);
    assert_eq!(
        class(&f("CRDET,141503.25,020326,1,10,-1.0,")),
        C::OutOfRange
    );
    assert_eq!(
        class(&f("CRDET,141503.25,020326,1,10,,250.0")),
        C::OutOfRange
    );
    // the errors carry the text and numbers
    assert_eq!(
        CircumFormat.parse(&f("CRDET,141503.25,020326,1,180.1,,")),
        Err(ReceiverError::OutOfRange {
            field: "bearing",
            value: 180.1,
            min: 0.0,
            max: 180.0
        })
    );
    assert_eq!(
        CircumFormat.parse("$CRDET,1*00"),
        Err(ReceiverError::Line(SentenceError::BadChecksum {
            expected: drivers::sentence::checksum("CRDET,1"),
            actual: 0
        }))
    );
    let e = CircumFormat.parse(&f("CRDET,1,2")).unwrap_err();
    assert_eq!(e.to_string(), "wrong field count: got 2, expected 6");
}

#[test]
fn the_codec_resumes_after_every_error_class_and_counts_them() {
    let good = CircumFormat.format(&detection());
    let f = |body: &str| frame(body);
    let overlong = format!("${}*00\r\n", "A".repeat(600));
    let lines = [
        "garbage before\r\n".to_string(),
        "$CRDET,1,2,3".to_string(), // cut off by the next '$': partial
        good.clone(),
        overlong,
        "$CRDET,141503.25,020326,4711,120.0,,\r\n".into(),
        "$CRDET,141503.25,020326,4711,120.0,,*G1\r\n".into(),
        "$CRDET,141503.25,020326,4711,120.0,,*00\r\n".into(),
        f("OSI,1,2"),
        f("CRDET,1,2"),
        f("CRDET,141503.25,020326,x,120.0,,"),
        f("CRDET,991503.25,020326,1,120.0,,"),
        f("CRDET,141503.25,020326,1,190.0,,"),
        good.clone(),
        "$CRDET,141503".into(), // the end of the stream: partial
    ];
    let input: String = lines.concat();
    let mut codec = ReceiverCodec::default();
    let items = decode_all(&mut codec, input.as_bytes());
    let c = codec.counters();
    assert_eq!(c.detections, 2);
    for class in ReceiverErrorClass::ALL {
        let expected = if class == ReceiverErrorClass::Partial {
            2
        } else {
            1
        };
        assert_eq!(c.get(class), expected, "{}", class.as_str());
    }
    assert_eq!(items.len() as u64, c.lines());
    assert_eq!(items[2].result, Ok(detection()));
    assert_eq!(items[2].line, good.trim_end());
    assert_eq!(c.named().count(), ReceiverErrorClass::ALL.len());
}

#[test]
fn the_codec_decodes_byte_by_byte_and_encodes_lines() {
    let mut codec = ReceiverCodec::default();
    let mut out = BytesMut::new();
    codec.encode(&detection(), &mut out).unwrap();
    codec.encode(detection(), &mut out).unwrap();
    codec.encode("noise", &mut out).unwrap();
    let bytes = out.to_vec();
    let mut buf = BytesMut::new();
    let mut got = Vec::new();
    for b in bytes {
        buf.extend_from_slice(&[b]);
        while let Some(d) = codec.decode(&mut buf).unwrap() {
            got.push(d);
        }
    }
    while let Some(d) = codec.decode_eof(&mut buf).unwrap() {
        got.push(d);
    }
    assert_eq!(got[0].result, Ok(detection()));
    assert_eq!(got[1].result, Ok(detection()));
    // garbage is reported as far as it has arrived: byte by byte, one item per byte
    assert_eq!(got.len(), 2 + "noise".len());
    assert!(got[2..]
        .iter()
        .all(|d| d.result.as_ref().unwrap_err().class() == ReceiverErrorClass::Garbage));
    assert_eq!(codec.counters().get(ReceiverErrorClass::Garbage), 5);
}

/// A vendor format beside ours: the codec takes any [`ReceiverFormat`].
struct Vendor;
impl ReceiverFormat for Vendor {
    fn parse(&self, line: &str) -> Result<RawDetection, ReceiverError> {
        // a vendor that only differs in its address (the checksum covers it, so re-frame)
        let body = drivers::sentence::verify(line)?;
        let body = body.replacen("VNDET", "CRDET", 1);
        CircumFormat.parse(&frame(&body))
    }
    fn format(&self, d: &RawDetection) -> String {
        let line = CircumFormat.format(d);
        let body = drivers::sentence::verify(&line)
            .unwrap()
            .replacen("CRDET", "VNDET", 1);
        frame(&body)
    }
}

#[test]
fn the_codec_takes_any_format() {
    let mut codec = ReceiverCodec::new(Vendor);
    let line = Vendor.format(&detection());
    assert!(line.starts_with("$VNDET,"), "{line}");
    let items = decode_all(&mut codec, line.as_bytes());
    assert_eq!(items[0].result, Ok(detection()));
    assert_eq!(codec.counters().detections, 1);
}

fn grid(decimals: u32, lo: i64, hi: i64) -> impl Strategy<Value = f64> {
    (lo..=hi).prop_map(move |k| k as f64 / 10f64.powi(decimals as i32))
}

fn raw_detection() -> impl Strategy<Value = RawDetection> {
    (
        (0u8..24, 0u8..60, grid(2, 0, 6099)),
        (1u8..=31, 1u8..=12, 0u8..100),
        any::<u32>(),
        grid(1, 0, 1800),
        prop::option::of(grid(1, 0, 1_000_000)),
        prop::option::of(grid(1, -1000, 2000)),
    )
        .prop_map(
            |((hour, minute, second), (day, month, year), tag, bearing_deg, range_m, snr_db)| {
                RawDetection {
                    time: NmeaTime {
                        hour,
                        minute,
                        second,
                    },
                    date: NmeaDate { day, month, year },
                    tag,
                    bearing_deg,
                    range_m,
                    snr_db,
                }
            },
        )
}

proptest! {
    #[test]
    fn every_detection_on_the_grid_round_trips(d in raw_detection()) {
        let line = CircumFormat.format(&d);
        prop_assert_eq!(CircumFormat.parse(&line), Ok(d));
        let mut codec = ReceiverCodec::default();
        let items = decode_all(&mut codec, line.as_bytes());
        prop_assert_eq!(items.len(), 1);
        prop_assert_eq!(&items[0].result, &Ok(d));
    }

    #[test]
    fn no_bytes_make_the_decoder_panic(data in prop::collection::vec(any::<u8>(), 0..600)) {
        check_receiver_invariants(&data);
    }

    #[test]
    fn mangled_lines_never_panic(
        d in raw_detection(),
        cuts in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..4),
    ) {
        let mut bytes = CircumFormat.format(&d).into_bytes();
        for (i, b) in cuts {
            let at = i.index(bytes.len());
            bytes[at] = b;
        }
        let mut data = vec![7u8];
        data.extend_from_slice(&bytes);
        data.extend_from_slice(&bytes);
        let (items, _) = check_receiver_invariants(&data);
        prop_assert!(items >= 1);
    }
}
