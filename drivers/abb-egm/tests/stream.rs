//! The receiver against the simulated controller on loopback.

use abb_egm::sim::{EgmStream, StreamOptions};
use abb_egm::udp::EgmReceiver;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::Duration;

fn joints() -> abb_egm::sim::JointSource {
    Arc::new(|t: Duration| {
        let a = t.as_secs_f64();
        let q: Vec<f64> = (0..6).map(|k| 10.0 * (a + k as f64).sin()).collect();
        (q.clone(), q)
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_250_hz_stream_loses_only_what_the_sequence_numbers_explain() {
    let localhost: IpAddr = "127.0.0.1".parse().unwrap();
    let mut rx = EgmReceiver::bind(SocketAddr::new(localhost, 0), localhost)
        .await
        .unwrap();
    let opts = StreamOptions {
        cycle: Duration::from_millis(4),
        jitter: Duration::from_micros(500),
        loss: 0.05,
        seed: 7,
        ..StreamOptions::default()
    };
    let stream = EgmStream::start(rx.local_addr().unwrap(), opts, joints()).unwrap();
    let mut got = 0u64;
    let mut last_mono = 0;
    let mut first_seq = 0;
    let mut last_seq = 0;
    while got < 2500 {
        let r = tokio::time::timeout(Duration::from_secs(5), rx.recv())
            .await
            .expect("stream alive")
            .unwrap();
        assert_eq!(r.sample.joints_deg.len(), 6);
        assert!(r.received.mono_ns >= last_mono);
        last_mono = r.received.mono_ns;
        if got == 0 {
            first_seq = r.sample.seqno;
        }
        last_seq = r.sample.seqno;
        got += 1;
    }
    let dropped = stream
        .dropped_seqnos()
        .into_iter()
        .filter(|&q| q > first_seq && q < last_seq)
        .count() as u64;
    stream.stop();
    let s = rx.stats();
    assert_eq!(
        s.seq.lost, dropped,
        "drops the sequence numbers do not explain: {s:?}"
    );
    // Everything the simulator sent up to the last received datagram arrived, and every
    // missing sequence number is one the simulator chose to drop.
    assert_eq!(s.seq.received, got);
    assert!(s.seq.lost > 50, "5% loss: {s:?}");
    assert_eq!(
        s.wrong_source + s.malformed + s.oversized + s.stale,
        0,
        "{s:?}"
    );
    assert_eq!(s.seq.resets, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_source_malformed_truncated_and_oversized_datagrams_are_counted() {
    let localhost: IpAddr = "127.0.0.1".parse().unwrap();
    let mut rx = EgmReceiver::bind(SocketAddr::new(localhost, 0), localhost)
        .await
        .unwrap();
    let target = rx.local_addr().unwrap();
    let controller = UdpSocket::bind("127.0.0.1:0").unwrap();
    let good = abb_egm::encode_robot(&abb_egm::RobotSample {
        seqno: 3,
        tm_ms: 0,
        joints_deg: vec![1.0; 6],
        external_deg: Vec::new(),
        planned_deg: vec![1.0; 6],
        robot_time_s: None,
        motor: abb_egm::codec::MotorState::On,
        rapid: abb_egm::codec::RapidState::Running,
        mci: abb_egm::codec::MciState::Running,
        rapid_data: None,
    });
    controller.send_to(&[0xFF, 0x00, 0x13], target).unwrap();
    controller.send_to(&good[..good.len() / 2], target).unwrap();
    controller.send_to(&vec![0u8; 5000], target).unwrap();
    // Another host on the loopback network (127.0.0.2) is not the controller.
    let other = UdpSocket::bind("127.0.0.2:0").ok();
    if let Some(o) = &other {
        o.send_to(&good, target).unwrap();
    }
    controller.send_to(&good, target).unwrap();
    let r = tokio::time::timeout(Duration::from_secs(5), rx.recv())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(r.sample.seqno, 3);
    let s = rx.stats();
    assert_eq!((s.malformed, s.oversized), (2, 1), "{s:?}");
    assert_eq!(s.wrong_source, u64::from(other.is_some()), "{s:?}");
}

fn datagram(seqno: u32) -> Vec<u8> {
    use abb_egm::codec::{MciState, MotorState, RapidState, RobotSample};
    abb_egm::encode_robot(&RobotSample {
        seqno,
        tm_ms: seqno * 4,
        joints_deg: vec![0.0; 6],
        external_deg: Vec::new(),
        planned_deg: vec![0.0; 6],
        robot_time_s: None,
        motor: MotorState::On,
        rapid: RapidState::Running,
        mci: MciState::Running,
        rapid_data: None,
    })
}

/// A forged datagram far ahead of the stream, from the controller's own port, and one from
/// another port of the controller's address: the real stream goes on, nothing is lost.
#[tokio::test]
async fn forged_datagrams_do_not_make_the_real_stream_stale() {
    let localhost: IpAddr = "127.0.0.1".parse().unwrap();
    let mut rx = EgmReceiver::bind(SocketAddr::new(localhost, 0), localhost)
        .await
        .unwrap();
    let to = rx.local_addr().unwrap();
    let controller = UdpSocket::bind("127.0.0.1:0").unwrap();
    let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
    for s in 1..=10 {
        controller.send_to(&datagram(s), to).unwrap();
    }
    controller.send_to(&datagram(910), to).unwrap();
    attacker.send_to(&datagram(2000), to).unwrap();
    for s in 11..=20 {
        controller.send_to(&datagram(s), to).unwrap();
    }
    let mut seqs = Vec::new();
    while seqs.len() < 20 {
        let r = tokio::time::timeout(Duration::from_secs(5), rx.recv())
            .await
            .expect("stream alive")
            .unwrap();
        seqs.push(r.sample.seqno);
    }
    assert_eq!(seqs, (1..=20).collect::<Vec<_>>());
    let st = rx.stats();
    assert_eq!(st.unconfirmed, 1);
    assert_eq!(st.wrong_source, 1);
    assert_eq!(st.stale, 0);
    assert_eq!(st.seq.lost, 0);
}
