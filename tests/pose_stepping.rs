//! Pose stepping end to end on loopback: the RWS client commands a pose, the simulated
//! controller executes it as CalibStep.mod would, and the EGM stream shows the robot
//! standing at the target when RAPID reports it done.

use abb_egm::udp::EgmReceiver;
use abb_rws::client::{RwsClient, RwsOptions};
use cablecal_daemon::sim::robot::run_sim_robot;
use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn move_to_returns_when_the_robot_stands_at_the_target() {
    let localhost = "127.0.0.1".parse().unwrap();
    let mut egm = EgmReceiver::bind("127.0.0.1:0".parse().unwrap(), localhost)
        .await
        .unwrap();
    let target = egm.local_addr().unwrap();
    let (addr_tx, addr_rx) = tokio::sync::oneshot::channel();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let sim = tokio::spawn(async move {
        run_sim_robot(
            target,
            Some("127.0.0.1:0".parse().unwrap()),
            abb_rws::version::Version::V1,
            move |a| {
                let _ = addr_tx.send(a);
            },
            async {
                let _ = stop_rx.await;
            },
        )
        .await
    });
    let (rws, _) = addr_rx.await.unwrap().expect("RWS address");
    let mut client = RwsClient::new(RwsOptions::new(&rws, "Default User", "robotics")).unwrap();
    let goal = [20.0, -15.0, 10.0, 30.0, 40.0, -50.0];
    let n = tokio::time::timeout(
        Duration::from_secs(30),
        client.move_to(&goal, Duration::from_secs(20)),
    )
    .await
    .expect("bounded")
    .unwrap();
    assert_eq!(n, 1);
    let done_at = hostclock::Stamp::now().wall_ns as f64 * 1e-9;
    // The stream after "done" (older datagrams wait in the socket): the robot stands there.
    let mut checked = 0;
    while checked < 25 {
        let r = tokio::time::timeout(Duration::from_secs(2), egm.recv())
            .await
            .unwrap()
            .unwrap();
        if r.sample.robot_time_s.unwrap_or(0.0) < done_at {
            continue;
        }
        checked += 1;
        for (q, g) in r.sample.joints_deg.iter().zip(&goal) {
            assert!((q - g).abs() < 1e-6, "{:?}", r.sample.joints_deg);
        }
    }
    let q = client.joint_target().await.unwrap();
    assert!((q[3] - 30.0).abs() < 1e-4, "{q:?}");
    // A second pose.
    let n2 = client
        .move_to(&[0.0, 0.0, 0.0, 0.0, 30.0, 0.0], Duration::from_secs(20))
        .await
        .unwrap();
    assert_eq!(n2, 2);
    client.logout().await.unwrap();
    let _ = stop_tx.send(());
    sim.await.unwrap().unwrap();
}
