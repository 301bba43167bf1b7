//! The RWS client against the simulated server: digest authentication, session reuse,
//! re-authentication on 401, back-off on 503, RAPID variables and logout.

use abb_rws::client::{RwsClient, RwsError, RwsOptions};
use abb_rws::resource::jointtarget_literal;
use abb_rws::sim::{RwsSim, RwsSimOptions};
use std::sync::Arc;
use std::time::Duration;

async fn setup() -> (RwsSim, RwsClient) {
    let opts = RwsSimOptions {
        joints: Arc::new(|| [10.5, -20.25, 30.0, 0.0, 45.0, -90.0]),
        ..RwsSimOptions::default()
    };
    let sim = RwsSim::start("127.0.0.1:0".parse().unwrap(), opts)
        .await
        .unwrap();
    let mut o = RwsOptions::new(
        &format!("http://{}", sim.addr()),
        "Default User",
        "robotics",
    );
    o.min_interval = Duration::from_millis(5);
    o.busy_backoff = Duration::from_millis(10);
    (sim, RwsClient::new(o).unwrap())
}

#[tokio::test]
async fn digest_once_then_the_session_is_reused() {
    let (sim, mut c) = setup().await;
    assert_eq!(
        c.joint_target().await.unwrap(),
        [10.5, -20.25, 30.0, 0.0, 45.0, -90.0]
    );
    for _ in 0..5 {
        c.joint_target().await.unwrap();
    }
    assert_eq!(c.execution_state().await.unwrap(), "running");
    assert_eq!(c.ctrl_state().await.unwrap(), "motoron");
    let s = sim.counts();
    assert_eq!((s.handshakes, s.challenges), (1, 1), "{s:?}");
    assert_eq!(c.counts().handshakes, 1);
    c.logout().await.unwrap();
    assert_eq!(sim.counts().logouts, 1);
}

#[tokio::test]
async fn an_expired_session_is_reauthenticated() {
    let (sim, mut c) = setup().await;
    c.joint_target().await.unwrap();
    sim.expire_sessions();
    assert_eq!(c.joint_target().await.unwrap()[0], 10.5);
    assert_eq!(c.counts().reauthentications, 1);
    assert_eq!(sim.counts().handshakes, 2);
}

#[tokio::test]
async fn busy_replies_are_retried_after_a_back_off() {
    let (sim, mut c) = setup().await;
    c.joint_target().await.unwrap();
    sim.busy_for(2);
    c.joint_target().await.unwrap();
    assert_eq!(c.counts().busy_backoffs, 2);
    sim.busy_for(10);
    assert!(matches!(c.joint_target().await, Err(RwsError::Busy { .. })));
}

#[tokio::test]
async fn pose_stepping_variables_are_written_and_read_back() {
    let (sim, mut c) = setup().await;
    let target = jointtarget_literal(&[0.0, -30.0, 30.0, 0.0, 60.0, 0.0]).unwrap();
    c.write_symbol("CalibStep", "target", &target)
        .await
        .unwrap();
    c.write_symbol("CalibStep", "command", "7").await.unwrap();
    assert_eq!(
        sim.symbol("CalibStep", "target").as_deref(),
        Some(target.as_str())
    );
    sim.set_symbol("CalibStep", "done", "7");
    assert_eq!(c.read_symbol("CalibStep", "done").await.unwrap(), "7");
}

#[tokio::test]
async fn wrong_credentials_are_refused_without_looping() {
    let (sim, _) = setup().await;
    let o = RwsOptions::new(&format!("http://{}", sim.addr()), "Default User", "wrong");
    let mut bad = RwsClient::new(o).unwrap();
    let err = bad.joint_target().await.unwrap_err();
    assert!(matches!(err, RwsError::Unauthorized { .. }), "{err}");
    assert!(
        !format!("{err} {bad:?}").contains("wrong"),
        "the password never appears"
    );
    assert_eq!(sim.counts().challenges, 2);
}
