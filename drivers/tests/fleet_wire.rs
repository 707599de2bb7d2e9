//! The sans-IO fleet datagram: layout, refusals and their counters, key handling, round-trip and
//! bit-flip properties.

use drivers::fleet::{
    encode, Datagram, Dropped, FleetConfig, FleetConfigError, FleetKey, KeyError, Receiver,
    RxCounters, Sender, HEADER_LEN, MIN_DATAGRAM_LEN, TAG_LEN,
};
use proptest::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Report {
    x: f64,
    y: f64,
    state: String,
}

fn key(byte: u8) -> FleetKey {
    FleetKey::new(vec![byte; 32]).expect("32 bytes is long enough")
}

fn report(x: f64) -> Report {
    Report {
        x,
        y: -2.5,
        state: "Circumnavigate".into(),
    }
}

#[test]
fn layout_is_header_json_tag() {
    let bytes = encode(
        &key(1),
        &Datagram {
            sender: 0x0102_0304,
            epoch: 5,
            seq: 6,
            sent_at: 1.5,
            payload: 7u8,
        },
    )
    .unwrap();
    // "7" is one JSON byte.
    assert_eq!(bytes.len(), HEADER_LEN + 1 + TAG_LEN);
    assert_eq!(&bytes[0..4], &[b'C', b'F', 1, 0]);
    assert_eq!(&bytes[4..8], &[1, 2, 3, 4]);
    assert_eq!(&bytes[8..16], &5u64.to_be_bytes());
    assert_eq!(&bytes[16..24], &6u64.to_be_bytes());
    assert_eq!(&bytes[24..32], &1.5f64.to_bits().to_be_bytes());
    assert_eq!(bytes[32], b'7');
}

#[test]
fn accepts_an_authentic_datagram_with_its_age() {
    let mut tx = Sender::new(1, 100, &key(1));
    let mut rx = Receiver::new(2, &key(1), 5.0);
    let bytes = tx.encode(10.0, &report(3.0)).unwrap();
    let got = rx.accept::<Report>(&bytes, 11.25).unwrap();
    assert_eq!(got.datagram.sender, 1);
    assert_eq!(got.datagram.epoch, 100);
    assert_eq!(got.datagram.seq, 0);
    assert_eq!(got.datagram.sent_at, 10.0);
    assert_eq!(got.datagram.payload, report(3.0));
    assert_eq!(got.age_s, 1.25);
    assert_eq!(tx.next_seq(), 1);
    assert_eq!(rx.last_accepted(1), Some((100, 0)));
    assert_eq!(
        rx.counters(),
        RxCounters {
            accepted: 1,
            ..RxCounters::default()
        }
    );
}

#[test]
fn wrong_key_and_flipped_byte_are_forged() {
    let mut rx = Receiver::new(2, &key(1), 5.0);
    let mut wrong = Sender::new(1, 1, &key(9));
    let bytes = wrong.encode(0.0, &report(1.0)).unwrap();
    assert_eq!(
        rx.accept::<Report>(&bytes, 0.0),
        Err(Dropped::Forged { claimed_sender: 1 })
    );

    let mut right = Sender::new(1, 1, &key(1));
    let mut bytes = right.encode(0.0, &report(1.0)).unwrap();
    // Change the payload's x digit ("1" -> "9"): still valid JSON, so only the MAC can catch it.
    let at = HEADER_LEN + bytes[HEADER_LEN..].iter().position(|&b| b == b'1').unwrap();
    bytes[at] = b'9';
    assert_eq!(
        rx.accept::<Report>(&bytes, 0.0),
        Err(Dropped::Forged { claimed_sender: 1 })
    );
    assert_eq!(rx.counters().forged, 2);
    assert_eq!(rx.counters().accepted, 0);
    // A forged datagram does not move the sender's sequence: the genuine one still gets in.
    let genuine = right.encode(0.0, &report(1.0)).unwrap();
    assert!(rx.accept::<Report>(&genuine, 0.0).is_ok());
}

#[test]
fn same_datagram_twice_and_older_sequence_are_replays() {
    let mut tx = Sender::new(1, 7, &key(1));
    let mut rx = Receiver::new(2, &key(1), 5.0);
    let first = tx.encode(0.0, &report(1.0)).unwrap();
    let second = tx.encode(0.1, &report(2.0)).unwrap();
    assert!(rx.accept::<Report>(&first, 0.2).is_ok());
    assert_eq!(
        rx.accept::<Report>(&first, 0.2),
        Err(Dropped::Replayed {
            sender: 1,
            epoch: 7,
            seq: 0,
            last_epoch: 7,
            last_seq: 0
        })
    );
    assert!(rx.accept::<Report>(&second, 0.2).is_ok());
    assert!(matches!(
        rx.accept::<Report>(&first, 0.2),
        Err(Dropped::Replayed {
            seq: 0,
            last_seq: 1,
            ..
        })
    ));
    let c = rx.counters();
    assert_eq!((c.accepted, c.replayed, c.dropped()), (2, 2, 2));
    assert_eq!(
        c.named(),
        [
            ("accepted", 2),
            ("forged", 0),
            ("replayed", 2),
            ("late", 0),
            ("future", 0),
            ("malformed", 0),
            ("from_self", 0)
        ]
    );
}

#[test]
fn restarted_sender_new_epoch_accepted_old_epoch_refused() {
    let mut rx = Receiver::new(2, &key(1), 5.0);
    let mut first_run = Sender::new(1, 1_000, &key(1));
    for _ in 0..5 {
        let bytes = first_run.encode(0.0, &report(0.0)).unwrap();
        rx.accept::<Report>(&bytes, 0.0).unwrap();
    }
    let recorded = first_run.encode(0.0, &report(0.0)).unwrap();
    // Restart: sequence back to 0 in a larger epoch.
    let mut second_run = Sender::new(1, 2_000, &key(1));
    let bytes = second_run.encode(1.0, &report(0.0)).unwrap();
    let got = rx.accept::<Report>(&bytes, 1.0).unwrap();
    assert_eq!((got.datagram.epoch, got.datagram.seq), (2_000, 0));
    // A datagram of the earlier run, though fresh and never seen, is refused.
    assert!(matches!(
        rx.accept::<Report>(&recorded, 1.0),
        Err(Dropped::Replayed {
            epoch: 1_000,
            seq: 5,
            last_epoch: 2_000,
            last_seq: 0,
            ..
        })
    ));
    // forget() lets a sender whose epoch went back in again.
    rx.forget(1);
    assert!(rx.accept::<Report>(&recorded, 1.0).is_ok());
}

#[test]
fn late_and_future_timestamps_are_refused() {
    let mut tx = Sender::new(1, 1, &key(1));
    let mut rx = Receiver::new(2, &key(1), 5.0);
    let old = tx.encode(100.0, &report(0.0)).unwrap();
    match rx.accept::<Report>(&old, 106.5) {
        Err(Dropped::Late {
            sender: 1,
            age_s,
            max_age_s,
        }) => {
            assert_eq!(age_s, 6.5);
            assert_eq!(max_age_s, 5.0);
        }
        other => panic!("expected late, got {other:?}"),
    }
    let ahead = tx.encode(120.0, &report(0.0)).unwrap();
    assert!(matches!(
        rx.accept::<Report>(&ahead, 110.0),
        Err(Dropped::Future { ahead_s, .. }) if ahead_s == 10.0
    ));
    // Exactly max age is still in.
    let edge = tx.encode(100.0, &report(0.0)).unwrap();
    assert!(rx.accept::<Report>(&edge, 105.0).is_ok());
    let c = rx.counters();
    assert_eq!((c.late, c.future, c.accepted), (1, 1, 1));
}

#[test]
fn malformed_datagrams_are_refused_and_counted() {
    let k = key(1);
    let mut rx = Receiver::new(2, &k, 5.0);
    let good = Sender::new(1, 1, &k).encode(0.0, &report(0.0)).unwrap();

    assert_eq!(
        rx.accept::<Report>(&good[..MIN_DATAGRAM_LEN - 1], 0.0),
        Err(Dropped::TooShort {
            len: MIN_DATAGRAM_LEN - 1,
            min: MIN_DATAGRAM_LEN
        })
    );
    assert!(matches!(
        rx.accept::<Report>(&[], 0.0),
        Err(Dropped::TooShort { len: 0, .. })
    ));
    let mut magic = good.clone();
    magic[0] = b'X';
    assert_eq!(
        rx.accept::<Report>(&magic, 0.0),
        Err(Dropped::BadMagic { got: [b'X', b'F'] })
    );
    let mut version = good.clone();
    version[2] = 2;
    assert_eq!(
        rx.accept::<Report>(&version, 0.0),
        Err(Dropped::BadVersion { got: 2 })
    );
    // Authentic, but the payload is not a Report (a peer running other software).
    let other = encode(
        &k,
        &Datagram {
            sender: 1,
            epoch: 1,
            seq: 0,
            sent_at: 0.0,
            payload: vec![1, 2, 3],
        },
    )
    .unwrap();
    assert!(matches!(
        rx.accept::<Report>(&other, 0.0),
        Err(Dropped::BadPayload { sender: 1, .. })
    ));
    let nan = sign_raw(1, f64::NAN);
    assert!(matches!(
        rx.accept::<Report>(&nan, 0.0),
        Err(Dropped::BadTimestamp { sender: 1, .. })
    ));
    assert_eq!(rx.counters().malformed, 6);
    // A bad payload did not use up the sequence number: the genuine seq 0 still gets in.
    assert!(rx.accept::<Report>(&good, 0.0).is_ok());
}

/// A datagram with a valid MAC (key bytes all 1) whose timestamp bits are `sent_at`, which our
/// encoder refuses to write when not finite.
fn sign_raw(sender: u32, sent_at: f64) -> Vec<u8> {
    use hmac::{Hmac, Mac};
    let good = encode(
        &key(1),
        &Datagram {
            sender,
            epoch: 1,
            seq: 0,
            sent_at: 0.0,
            payload: 1u8,
        },
    )
    .unwrap();
    let mut body = good[..good.len() - TAG_LEN].to_vec();
    body[24..32].copy_from_slice(&sent_at.to_bits().to_be_bytes());
    let mut mac = Hmac::<sha2::Sha256>::new_from_slice(&[1u8; 32]).unwrap();
    mac.update(&body);
    body.extend_from_slice(&mac.finalize().into_bytes());
    body
}

#[test]
fn own_datagrams_are_dropped_as_from_self() {
    let k = key(1);
    let mut me_tx = Sender::new(2, 1, &k);
    let mut me_rx = Receiver::new(2, &k, 5.0);
    let bytes = me_tx.encode(0.0, &report(0.0)).unwrap();
    assert_eq!(
        me_rx.accept::<Report>(&bytes, 0.0),
        Err(Dropped::FromSelf { sender: 2 })
    );
    assert_eq!(me_rx.counters().from_self, 1);
}

#[test]
fn encode_refuses_oversized_and_non_finite() {
    let k = key(1);
    let mut tx = Sender::new(1, 1, &k);
    assert!(tx.encode(f64::INFINITY, &1u8).is_err());
    let huge = "x".repeat(70_000);
    let err = tx.encode(0.0, &huge).unwrap_err().to_string();
    assert!(err.contains("70066 bytes"), "{err}");
    // Failed encodes do not use up sequence numbers.
    assert_eq!(tx.next_seq(), 0);
}

fn config(toml_text: &str) -> FleetConfig {
    toml::from_str(toml_text).unwrap()
}

#[test]
fn config_key_sources_exactly_one_and_long_enough() {
    let base = "bind = \"127.0.0.1:0\"\nrate_hz = 2.0\nmax_age_s = 5.0\n";
    let neither = config(base);
    assert_eq!(neither.validate(), Err(FleetConfigError::NoKeySource));
    let both = config(&format!("{base}key_env = \"K\"\nkey_file = \"/k\"\n"));
    assert_eq!(both.validate(), Err(FleetConfigError::BothKeySources));

    let env = config(&format!("{base}key_env = \"CIRCUM_FLEET_KEY\"\n"));
    assert!(env.validate().is_ok());
    let long = "0123456789abcdef0123456789abcdef";
    let got = env
        .load_key_with(|name| (name == "CIRCUM_FLEET_KEY").then(|| format!("{long}\n")))
        .unwrap();
    assert_eq!(got, FleetKey::new(long.as_bytes().to_vec()).unwrap());
    match env.load_key_with(|_| Some("short".into())) {
        Err(KeyError::TooShort {
            len: 5, min: 32, ..
        }) => {}
        other => panic!("expected too short, got {other:?}"),
    }
    assert!(matches!(
        env.load_key_with(|_| None),
        Err(KeyError::EnvUnset { name }) if name == "CIRCUM_FLEET_KEY"
    ));

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fleet.key");
    std::fs::write(&path, format!("  {long}\r\n")).unwrap();
    let file = config(&format!(
        "{base}key_file = {:?}\n",
        path.display().to_string()
    ));
    // A key others may read is refused with its mode, as `circum preflight` calls it NO-GO.
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o666)).unwrap();
    let exposed = file.load_key().unwrap_err().to_string();
    assert!(
        exposed.contains("has mode 0666") && exposed.contains("chmod 600"),
        "{exposed}"
    );
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    assert_eq!(file.load_key().unwrap(), got);
    let dir_key = config(&format!(
        "{base}key_file = {:?}\n",
        dir.path().display().to_string()
    ));
    let not_a_file = dir_key.load_key().unwrap_err().to_string();
    assert!(not_a_file.contains("is a directory"), "{not_a_file}");
    let missing = config(&format!("{base}key_file = \"/nonexistent/fleet.key\"\n"));
    assert!(missing
        .load_key()
        .unwrap_err()
        .to_string()
        .contains("/nonexistent/fleet.key"));
    // The key's bytes never show in Debug.
    assert_eq!(format!("{got:?}"), "FleetKey(32 bytes)");
}

#[test]
fn config_refuses_unknown_keys_and_bad_values() {
    let err = toml::from_str::<FleetConfig>(
        "bind = \"127.0.0.1:0\"\nrate_hz = 2.0\nmax_age_s = 5.0\nkey = \"secret\"\n",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("unknown field `key`"), "{err}");
    let both = config(
        "bind = \"0.0.0.0:7400\"\npeers = [\"10.0.0.2:7400\"]\nrate_hz = 2.0\nmax_age_s = 5.0\n\
         key_env = \"K\"\nmulticast = { group = \"239.255.70.1:7400\" }\n",
    );
    assert_eq!(both.validate(), Err(FleetConfigError::PeersAndMulticast));
    let unicast_group = config(
        "bind = \"0.0.0.0:7400\"\nrate_hz = 2.0\nmax_age_s = 5.0\nkey_env = \"K\"\n\
         multicast = { group = \"10.0.0.1:7400\" }\n",
    );
    assert!(matches!(
        unicast_group.validate(),
        Err(FleetConfigError::NotMulticast(_))
    ));
    let rate = config("bind = \"0.0.0.0:7400\"\nrate_hz = 0.0\nmax_age_s = 5.0\nkey_env = \"K\"\n");
    assert_eq!(rate.validate(), Err(FleetConfigError::Rate(0.0)));
    let multicast = config(
        "bind = \"0.0.0.0:7400\"\nrate_hz = 4.0\nmax_age_s = 5.0\nkey_env = \"K\"\n\
         multicast = { group = \"239.255.70.1:7400\" }\n",
    );
    assert!(multicast.validate().is_ok());
    assert_eq!(
        multicast.destinations(),
        vec!["239.255.70.1:7400".parse().unwrap()]
    );
    assert_eq!(multicast.period_s(), 0.25);
    let m = multicast.multicast.unwrap();
    assert_eq!((m.ttl, m.loopback), (1, true));
}

proptest! {
    #[test]
    fn any_payload_round_trips(
        sender in 0u32..1000,
        epoch in any::<u64>(),
        seq in any::<u64>(),
        sent_at in -1.0e9f64..1.0e9,
        x in any::<f64>().prop_filter("JSON has no NaN/inf", |v| v.is_finite()),
        words in proptest::collection::vec(".*", 0..8),
        numbers in proptest::collection::vec(any::<i64>(), 0..16),
    ) {
        let k = key(3);
        let payload = (x, words, numbers);
        let bytes = encode(&k, &Datagram { sender, epoch, seq, sent_at, payload: payload.clone() }).unwrap();
        let mut rx = Receiver::new(u32::MAX, &k, 1.0);
        let got = rx.accept::<(f64, Vec<String>, Vec<i64>)>(&bytes, sent_at).unwrap();
        prop_assert_eq!(got.datagram, Datagram { sender, epoch, seq, sent_at, payload });
        prop_assert_eq!(got.age_s, 0.0);
    }

    #[test]
    fn any_single_bit_flip_is_refused(
        text in ".{0,40}",
        value in any::<i32>(),
        bit in any::<proptest::sample::Index>(),
    ) {
        let k = key(4);
        let bytes = Sender::new(1, 9, &k).encode(50.0, &(text, value)).unwrap();
        let bit = bit.index(bytes.len() * 8);
        let mut flipped = bytes.clone();
        flipped[bit / 8] ^= 1 << (bit % 8);
        let mut rx = Receiver::new(2, &k, 5.0);
        prop_assert!(rx.accept::<(String, i32)>(&flipped, 50.0).is_err());
        prop_assert_eq!(rx.counters().dropped(), 1);
        // The unaltered datagram is accepted by the same receiver.
        prop_assert!(rx.accept::<(String, i32)>(&bytes, 50.0).is_ok());
    }
}
