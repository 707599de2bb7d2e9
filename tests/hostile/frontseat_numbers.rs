//! A frontseat that sends not-a-number (issue 28, item 8): `$C` with a `nan` or `inf` heading
//! and `$OSI` with a NaN latitude or an infinite longitude once went uncounted (71,000 in a
//! flood, `bad_number` 0) and preflight against such a frontseat said GO. A fake frontseat on
//! loopback sends only those; preflight must be NO-GO, with the errors counted in its line.

use std::io::Write as _;
use std::net::TcpListener;
use std::time::{Duration, Instant};

use drivers::sentence::frame;

use crate::common::circum_in;

/// A frontseat on 127.0.0.1 that answers nothing but sends bad numbers at 20 Hz to its first
/// client, for at most `for_s` or until the client leaves. Returns its address.
fn nan_frontseat(for_s: f64) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = listener.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        let Ok((mut stream, _)) = listener.accept() else {
            return;
        };
        let bodies = [
            "CnanP0.0R0.0T20.0D0.0",
            "CinfP0.0R0.0T20.0D0.0",
            "OSI,8080808080,N,0,NaN,-74.6336000,0.00,0.0,N,0.0,P0.0,-12.50",
            "OSI,8080808080,N,0,40.3378000,inf,0.00,0.0,N,0.0,P0.0,-12.50",
        ];
        let started = Instant::now();
        for body in bodies.iter().cycle() {
            if started.elapsed().as_secs_f64() > for_s
                || stream.write_all(frame(body).as_bytes()).is_err()
            {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    });
    address
}

#[test]
fn preflight_against_a_frontseat_of_nans_is_no_go_and_counts_them() {
    let dir = tempfile::tempdir().unwrap();
    let tcp = nan_frontseat(20.0);
    let shipped = std::fs::read_to_string(crate::config("lab-one-vehicle.toml")).unwrap();
    assert!(
        shipped.contains("127.0.0.1:5000"),
        "the shipped frontseat address moved"
    );
    let config = dir.path().join("lab.toml");
    std::fs::write(&config, shipped.replace("127.0.0.1:5000", &tcp)).unwrap();
    let logs = dir.path().join("logs");
    let (code, stdout, stderr) = circum_in(
        dir.path(),
        &[
            "preflight",
            config.to_str().unwrap(),
            "--vehicle",
            "0",
            "--frontseat-wait-s",
            "2",
            "--log-dir",
            logs.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert_eq!(code, Some(1), "{stdout}\n{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.contains(" frontseat "))
        .unwrap_or_else(|| panic!("no frontseat line in {stdout}"));
    assert!(line.starts_with("NO-GO frontseat "), "{line}");
    for says in [
        "first refused: bad number in $C field heading: \"nan\"",
        "the $OSI's lat did not read: the frontseat sends numbers that are none",
        "every $C was refused: the link goes stale without one",
    ] {
        assert!(line.contains(says), "wanted {says:?} in: {line}");
    }
    assert!(
        stderr.contains("error: preflight: NO-GO on 1 of 10 item(s): frontseat"),
        "{stderr}"
    );
}
