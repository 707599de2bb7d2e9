//! Listening to the frontseat before a launch: opens its transport and drives the executive's own
//! sans-IO [`FrontseatLink`] (its `$OSD` request, its poll schedule), never giving it a command,
//! and keeps the first `$C`, `$OSI` and fix with the codec's sentence and error counts.

use std::time::Duration;

use drivers::codec::Decoded;
use drivers::frontseat::{instant_at, FrontseatConfig, FrontseatLink};
use drivers::sentence::Sentence;
use drivers::transport::FramedTransport;
use futures::{SinkExt as _, StreamExt as _};
use tokio::time::Instant;

use crate::checks::{Fix, FrontseatSeen, Heard};

/// [`listen`] on a runtime of its own, for a caller that has none.
pub fn listen_blocking(
    frontseat: &FrontseatConfig,
    wait: Duration,
) -> std::io::Result<FrontseatSeen> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    Ok(runtime.block_on(listen(frontseat, wait)))
}

/// Opens the frontseat, lets the link poll it with its `$OSD` at its poll period and takes the
/// first `$C`, `$OSI` and fix, for at most `wait` from the start (the connection included).
pub async fn listen(frontseat: &FrontseatConfig, wait: Duration) -> FrontseatSeen {
    let target = frontseat.transport.to_string();
    let started = Instant::now();
    let deadline = started + wait;
    let connect = Duration::from_secs_f64(frontseat.connect_timeout_s).min(wait);
    let mut framed = match frontseat
        .transport
        .connect_with_max_line(connect, frontseat.max_line)
        .await
    {
        Ok(f) => f,
        Err(e) => {
            return FrontseatSeen::Unreachable {
                target,
                why: e.to_string(),
            }
        }
    };
    framed.codec_mut().set_checksum_policy(frontseat.checksum);
    let secs = || started.elapsed().as_secs_f64();
    // Never given a command or a mission request, the link asks only for `$OSD`.
    let mut link = FrontseatLink::new(frontseat.link.clone());
    link.on_connected(secs());
    let mut heard = Heard::default();
    // Each pass sends what is due, then reads a line or sleeps to the link's next deadline.
    while !heard.complete() && Instant::now() < deadline {
        link.poll(secs());
        // The preflight reports what it heard, not the link's conditions.
        link.take_events();
        if let Err(why) = send_polls(&mut framed, &mut link, deadline, &mut heard).await {
            heard.ended = why;
            break;
        }
        let wake = link
            .next_deadline()
            .map_or(deadline, |t| instant_at(started, t).min(deadline));
        match tokio::time::timeout_at(wake, framed.next()).await {
            Err(_) => continue,
            Ok(None) => {
                heard.ended = Some("the frontseat closed the connection".into());
                break;
            }
            Ok(Some(Err(e))) => {
                heard.ended = Some(format!("reading failed: {e}"));
                break;
            }
            Ok(Some(Ok(decoded))) => {
                let at_s = secs();
                if let Ok(sentence) = &decoded.result {
                    link.on_sentence(at_s, sentence);
                }
                take(&mut heard, decoded, at_s);
            }
        }
    }
    heard.listened_s = secs();
    let counters = framed.codec().counters();
    heard.sentences = counters.sentences;
    heard.errors = counters.errors();
    FrontseatSeen::Heard {
        target,
        heard: Box::new(heard),
    }
}

/// Writes the link's `$OSD` requests, counting them; Err when listening must end (with why, or
/// None when the deadline came while writing).
async fn send_polls(
    framed: &mut FramedTransport,
    link: &mut FrontseatLink,
    deadline: Instant,
    heard: &mut Heard,
) -> Result<(), Option<String>> {
    for sentence in link.take_transmits() {
        // Only data requests go out, whatever the link asks: the preflight never commands.
        if !matches!(sentence, Sentence::Osd(_)) {
            continue;
        }
        match tokio::time::timeout_at(deadline, framed.send(sentence)).await {
            Ok(Ok(())) => heard.polls += 1,
            Ok(Err(e)) => return Err(Some(format!("writing $OSD failed: {e}"))),
            Err(_) => return Err(None),
        }
    }
    Ok(())
}

/// Keeps the first of each kind the preflight reports.
fn take(heard: &mut Heard, decoded: Decoded, at_s: f64) {
    let fix = |lat: Option<f64>, lon: Option<f64>, sentence| match (lat, lon) {
        // 0, 0 is what a frontseat without a GPS lock sends, not a place in a lake.
        (Some(lat_deg), Some(lon_deg)) if (lat_deg, lon_deg) != (0.0, 0.0) => Some(Fix {
            lat_deg,
            lon_deg,
            sentence,
            at_s,
        }),
        _ => None,
    };
    match decoded.result {
        Ok(Sentence::Compass(c)) => {
            heard.compass.get_or_insert((at_s, c));
        }
        Ok(Sentence::Osi(o)) => {
            if heard.fix.is_none() {
                heard.fix = fix(o.lat_deg, o.lon_deg, "$OSI");
            }
            heard.osi.get_or_insert((at_s, o));
        }
        Ok(Sentence::Gprmc(g)) if g.valid && heard.fix.is_none() => {
            heard.fix = fix(g.lat_deg, g.lon_deg, "$GPRMC");
        }
        Ok(_) => {}
        Err(e) => {
            heard
                .first_error
                .get_or_insert_with(|| format!("{e} in {:?}", decoded.line));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checks::frontseat_check;
    use crate::Verdict;
    use drivers::frontseat::ModePolicy;
    use drivers::sentence::frame;
    use drivers::transport::TransportConfig;
    use tokio::io::{AsyncBufReadExt as _, AsyncWriteExt as _, BufReader};
    use tokio::net::TcpListener;

    /// A frontseat on loopback that answers each `$OSD` with `answer`; gives every line it got.
    async fn fake_frontseat(
        answer: String,
    ) -> (FrontseatConfig, tokio::task::JoinHandle<Vec<String>>) {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let address = listener.local_addr().unwrap().to_string();
        let task = tokio::spawn(async move {
            let (socket, _) = listener.accept().await.unwrap();
            let (read, mut write) = socket.into_split();
            let mut lines = BufReader::new(read).lines();
            let mut got = Vec::new();
            // Until the preflight hangs up; a preflight that never did is cut off at 100 lines.
            while let Ok(Some(line)) = lines.next_line().await {
                if line.starts_with("$OSD") && write.write_all(answer.as_bytes()).await.is_err() {
                    break;
                }
                got.push(line);
                if got.len() >= 100 {
                    break;
                }
            }
            got
        });
        (FrontseatConfig::new(TransportConfig::Tcp { address }), task)
    }

    /// Listens for `wait_s`, bounded by a few seconds more; the verdict and every line sent.
    async fn listen_to(answer: String, wait_s: f64) -> (FrontseatSeen, Vec<String>) {
        let (config, frontseat) = fake_frontseat(answer).await;
        let limit = Duration::from_secs_f64(wait_s + 5.0);
        let seen = tokio::time::timeout(limit, listen(&config, Duration::from_secs_f64(wait_s)))
            .await
            .expect("listen ended within its wait");
        let got = tokio::time::timeout(limit, frontseat)
            .await
            .expect("the fake frontseat ended when the preflight hung up")
            .unwrap();
        (seen, got)
    }

    fn heard(seen: &FrontseatSeen) -> &Heard {
        match seen {
            FrontseatSeen::Heard { heard, .. } => heard,
            other => panic!("not heard: {other:?}"),
        }
    }

    #[tokio::test]
    async fn a_frontseat_that_answers_osd_is_heard_after_one_poll() {
        let answer = frame("C82.8P-3.89R-2.63T20.3D3.2")
            + &frame("OSI,8080808080,N,0,43.1234567,-70.7654321,0.00,0.0,N,0.0,P0.0,-15.25");
        let (seen, got) = listen_to(answer, 5.0).await;
        let h = heard(&seen);
        assert_eq!(h.compass.as_ref().map(|(_, c)| c.heading_deg), Some(82.8));
        assert_eq!(
            h.fix.map(|f| (f.lat_deg, f.sentence)),
            Some((43.1234567, "$OSI"))
        );
        assert_eq!((h.polls, h.sentences, h.errors), (1, 2, 0), "{h:?}");
        assert!(h.listened_s < 4.0, "waited for nothing: {h:?}");
        // The link's default request, and nothing else.
        assert_eq!(got, [frame("OSD,G,C,S,P").trim_end()], "sent {got:?}");
        let check = frontseat_check(&seen, &ModePolicy::default());
        assert_eq!(check.verdict, Verdict::Go, "{}", check.reason);
    }

    #[tokio::test]
    async fn a_frontseat_whose_compass_sends_nan_is_no_go_with_its_errors() {
        let (seen, got) = listen_to(frame("CnanP0.0R0.0T20.0D0.0"), 1.5).await;
        let h = heard(&seen);
        assert!(h.compass.is_none() && h.osi.is_none(), "{h:?}");
        // A poll at 0 s and at each 1 s period: every answer refused.
        assert_eq!((h.polls, h.errors, h.sentences), (2, 2, 0), "{h:?}");
        assert!(got.iter().all(|l| l.starts_with("$OSD,")), "sent {got:?}");
        let check = frontseat_check(&seen, &ModePolicy::default());
        assert_eq!(check.verdict, Verdict::NoGo, "{}", check.reason);
        assert!(
            check.reason.contains("2 refused line(s)"),
            "{}",
            check.reason
        );
    }

    #[tokio::test]
    async fn a_closed_port_is_unreachable_with_why() {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let address = listener.local_addr().unwrap().to_string();
        drop(listener);
        let config = FrontseatConfig::new(TransportConfig::Tcp { address });
        let wait = Duration::from_secs(2);
        let seen = tokio::time::timeout(Duration::from_secs(5), listen(&config, wait))
            .await
            .expect("a refused connect ends at once");
        let FrontseatSeen::Unreachable { target, why } = &seen else {
            panic!("{seen:?}");
        };
        assert!(target.starts_with("tcp 127.0.0.1:"), "{target}");
        assert!(!why.is_empty());
    }
}
