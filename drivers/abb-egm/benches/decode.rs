//! Per-datagram processing time of the EGM receiver's pure part (decode, source check and
//! sequence tracking): `cargo bench -p abb-egm --bench decode`.

use abb_egm::codec::{MciState, MotorState, RapidState, RobotSample, encode_robot};
use abb_egm::seq::SeqTracker;
use abb_egm::udp::{Verdict, classify};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::net::SocketAddr;

fn bench(c: &mut Criterion) {
    let sample = RobotSample {
        seqno: 1,
        tm_ms: 1000,
        joints_deg: vec![10.0, -20.0, 30.0, -40.0, 50.0, -60.0],
        external_deg: Vec::new(),
        planned_deg: vec![10.0, -20.0, 30.0, -40.0, 50.0, -60.0],
        robot_time_s: Some(1.7e9),
        motor: MotorState::On,
        rapid: RapidState::Running,
        mci: MciState::Running,
        rapid_data: None,
    };
    let bytes = encode_robot(&sample);
    let from: SocketAddr = "127.0.0.1:6510".parse().expect("address");
    let mut tracker = SeqTracker::default();
    let mut seq = 0u32;
    c.bench_function("egm/datagram/decode_check_track", |b| {
        b.iter(|| {
            seq = seq.wrapping_add(1);
            if let Verdict::Accept(s) = classify(black_box(&bytes), from, from.ip()) {
                black_box(tracker.observe(s.seqno.wrapping_add(seq)));
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
