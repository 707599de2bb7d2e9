//! Transport and frontseat configuration from TOML, and the framed TCP transport.

use std::time::Duration;

use drivers::frontseat::FrontseatConfig;
use drivers::sentence::{Osd, Sentence};
use drivers::transport::{TransportConfig, TransportError, DEFAULT_BAUD};
use futures::{SinkExt, StreamExt};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

#[test]
fn transport_config_from_toml() {
    let serial: TransportConfig =
        toml::from_str("kind = \"serial\"\npath = \"/dev/ttyUSB0\"\nbaud = 57600").unwrap();
    assert_eq!(
        serial,
        TransportConfig::Serial {
            path: "/dev/ttyUSB0".into(),
            baud: 57600
        }
    );
    let default_baud: TransportConfig =
        toml::from_str("kind = \"serial\"\npath = \"/dev/ttyS1\"").unwrap();
    assert_eq!(
        default_baud,
        TransportConfig::Serial {
            path: "/dev/ttyS1".into(),
            baud: DEFAULT_BAUD
        }
    );
    assert_eq!(DEFAULT_BAUD, 19200);
    let tcp: TransportConfig =
        toml::from_str("kind = \"tcp\"\naddress = \"127.0.0.1:5000\"").unwrap();
    assert_eq!(tcp.to_string(), "tcp 127.0.0.1:5000");
    let err = toml::from_str::<TransportConfig>("kind = \"tcp\"\naddress = \"x\"\nbaud = 9600")
        .unwrap_err();
    assert!(err.to_string().contains("baud"), "{err}");
    let err = toml::from_str::<TransportConfig>("kind = \"can\"").unwrap_err();
    assert!(err.to_string().contains("can"), "{err}");
}

#[test]
fn frontseat_config_from_toml_with_defaults() {
    let c: FrontseatConfig = toml::from_str(
        "transport = { kind = \"tcp\", address = \"127.0.0.1:5000\" }\n[link]\nno_data_timeout_s = 5.0\n\
         remote_helm_version_major = 5\noms_heading_reference = \"magnetic\"\n",
    )
    .unwrap();
    assert_eq!(c.link.no_data_timeout_s, 5.0);
    assert_eq!(c.link.poll_period_s, 1.0);
    assert_eq!(c.max_line, 512, "the longest real $OSI fits");
    assert_eq!(c.silence_reconnect_s, Some(30.0));
    // backoff doubles from 0.5 s to the 10 s cap
    let delays: Vec<f64> = (0..7).map(|a| c.backoff_s(a)).collect();
    assert_eq!(delays, [0.5, 1.0, 2.0, 4.0, 8.0, 10.0, 10.0]);
    let err = toml::from_str::<FrontseatConfig>(
        "transport = { kind = \"tcp\", address = \"a\" }\n[link]\npoll_period = 1.0\n",
    )
    .unwrap_err();
    assert!(err.to_string().contains("poll_period"), "{err}");
}

/// The Remote Helm version and the `$OMS` heading reference have no default: a frontseat table
/// without either (or without a link table) is refused, naming the key and its allowed values.
#[test]
fn the_remote_helm_version_and_the_oms_heading_reference_are_required() {
    use drivers::frontseat::{HEADING_REQUIRED, VERSION_REQUIRED};
    use drivers::sentence::HeadingReference;
    let table = |link: &str| {
        format!("transport = {{ kind = \"tcp\", address = \"127.0.0.1:5000\" }}\n{link}")
    };
    let refused = |link: &str| {
        toml::from_str::<FrontseatConfig>(&table(link))
            .expect_err(link)
            .to_string()
    };
    for (link, key) in [
        ("", VERSION_REQUIRED),
        (
            "[link]\noms_heading_reference = \"true\"\n",
            VERSION_REQUIRED,
        ),
        ("[link]\nremote_helm_version_major = 3\n", HEADING_REQUIRED),
    ] {
        let err = refused(link);
        assert!(err.contains(key), "{link:?}: {err}");
    }
    assert!(VERSION_REQUIRED.contains("link.remote_helm_version_major"));
    assert!(VERSION_REQUIRED.contains("feet") && VERSION_REQUIRED.contains("metres"));
    assert!(HEADING_REQUIRED.contains("link.oms_heading_reference"));
    assert!(HEADING_REQUIRED.contains("\"magnetic\" or \"true\""));
    let err = refused("[link]\nremote_helm_version_major = 3\noms_heading_reference = \"grid\"\n");
    assert!(err.contains("grid"), "{err}");
    // the $OSD letters the link lives on: a table without P would never see a leak
    let err = refused(
        "[link]\nremote_helm_version_major = 5\noms_heading_reference = \"magnetic\"\nosd_fields = [\"G\", \"C\", \"S\"]\n",
    );
    assert!(
        err.contains("link.osd_fields = [\"G\", \"C\", \"S\"] lacks \"P\": without $OPI no battery or leak fault is seen"),
        "{err}"
    );
    let err = refused(
        "[link]\nremote_helm_version_major = 5\noms_heading_reference = \"magnetic\"\nosd_fields = [\"C\", \"S\", \"P\"]\n",
    );
    assert!(err.contains("lacks \"G\""), "{err}");
    let c: FrontseatConfig = toml::from_str(&table(
        "[link]\nremote_helm_version_major = 3\noms_heading_reference = \"true\"\n",
    ))
    .expect("both named");
    assert_eq!(c.link.remote_helm_version_major, 3);
    assert_eq!(c.link.oms_heading_reference, HeadingReference::True);
    assert_eq!(
        c.link.units(),
        "Remote Helm 3: $OMS depth in feet, heading true (magnetic + the $OSI declination)"
    );
    let zero = FrontseatConfig {
        link: drivers::frontseat::LinkConfig {
            remote_helm_version_major: 0,
            ..c.link.clone()
        },
        ..c.clone()
    };
    let err = zero.validate().expect_err("version 0").to_string();
    assert!(err.contains("link.remote_helm_version_major = 0"), "{err}");
}

#[tokio::test]
async fn tcp_transport_frames_both_ways() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let address = listener.local_addr().unwrap().to_string();
    let server = tokio::spawn(async move {
        let (mut s, _) = listener.accept().await.unwrap();
        let mut got = vec![0u8; 19];
        s.read_exact(&mut got).await.unwrap();
        s.write_all(b"$ACK,8,0,0*5D\r\n").await.unwrap();
        got
    });
    let config = TransportConfig::Tcp { address };
    let mut framed = config.connect(Duration::from_secs(2)).await.unwrap();
    framed.send(Sentence::Osd(Osd::standard())).await.unwrap();
    let item = tokio::time::timeout(Duration::from_secs(2), framed.next())
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    assert_eq!(item.line, "$ACK,8,0,0*5D");
    assert!(matches!(item.result, Ok(Sentence::Ack(_))));
    let got = tokio::time::timeout(Duration::from_secs(2), server)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(got, b"$OSD,C,G,Y,S,D*3E\r\n");
}

#[tokio::test]
async fn connect_errors_name_the_target() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let address = listener.local_addr().unwrap().to_string();
    drop(listener);
    let err = TransportConfig::Tcp {
        address: address.clone(),
    }
    .connect(Duration::from_secs(2))
    .await
    .err()
    .expect("no listener");
    assert!(matches!(err, TransportError::Open { .. }));
    assert!(err.to_string().contains(&address), "{err}");
    let err = TransportConfig::Serial {
        path: "/nonexistent/tty".into(),
        baud: 19200,
    }
    .connect(Duration::from_secs(2))
    .await
    .err()
    .expect("no such port");
    assert!(err.to_string().contains("/nonexistent/tty"), "{err}");
}
