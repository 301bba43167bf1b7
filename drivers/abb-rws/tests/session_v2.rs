//! The RWS 2.0 client against the simulated OmniCore server: HTTPS with the controller's
//! self-signed certificate trusted only when configured, basic authentication, the v2.0
//! media types, edit mastership around RAPID writes, re-authentication, 503 back-off and
//! logout.

use abb_rws::client::{RwsClient, RwsError, RwsOptions};
use abb_rws::resource::jointtarget_literal;
use abb_rws::sim::{RwsSim, RwsSimOptions};
use abb_rws::version::Version;
use std::sync::Arc;
use std::time::Duration;

async fn server() -> RwsSim {
    let opts = RwsSimOptions {
        joints: Arc::new(|| [1.5, -2.25, 3.0, 0.0, 45.0, -90.0]),
        version: Version::V2,
        ..RwsSimOptions::default()
    };
    RwsSim::start("127.0.0.1:0".parse().unwrap(), opts)
        .await
        .unwrap()
}

fn options(sim: &RwsSim, password: &str) -> RwsOptions {
    let mut o = RwsOptions::new(&sim.url(), "Default User", password);
    o.version = Version::V2;
    o.ca_pem = sim.cert_pem().map(|p| p.as_bytes().to_vec());
    o.min_interval = Duration::from_millis(5);
    o.busy_backoff = Duration::from_millis(10);
    o
}

#[tokio::test]
async fn https_basic_auth_one_session_and_writes_under_edit_mastership() {
    let sim = server().await;
    assert!(sim.url().starts_with("https://"));
    let mut c = RwsClient::new(options(&sim, "robotics")).unwrap();
    assert_eq!(
        c.joint_target().await.unwrap(),
        [1.5, -2.25, 3.0, 0.0, 45.0, -90.0]
    );
    assert_eq!(c.execution_state().await.unwrap(), "running");
    assert_eq!(c.ctrl_state().await.unwrap(), "motoron");
    sim.set_symbol("CalibStep", "command", "0");
    let target = jointtarget_literal(&[10.0, 20.0, 30.0, 0.0, 40.0, 0.0]).unwrap();
    c.write_symbol("CalibStep", "target", &target)
        .await
        .unwrap();
    c.write_symbol("CalibStep", "command", "1").await.unwrap();
    assert_eq!(c.read_symbol("CalibStep", "command").await.unwrap(), "1");
    assert_eq!(sim.symbol("CalibStep", "target").unwrap(), target);
    let s = sim.counts();
    assert_eq!(s.handshakes, 1, "one session for every request: {s:?}");
    assert_eq!(s.mastership_requests, 2, "{s:?}");
    assert_eq!(s.refused, 0, "{s:?}");
    c.logout().await.unwrap();
    assert_eq!(sim.counts().logouts, 1);
}

#[tokio::test]
async fn the_self_signed_certificate_is_refused_unless_pinned_or_accepted() {
    let sim = server().await;
    let mut o = options(&sim, "robotics");
    o.ca_pem = None;
    let e = RwsClient::new(o.clone())
        .unwrap()
        .joint_target()
        .await
        .unwrap_err();
    assert!(matches!(e, RwsError::Transport { .. }), "{e}");
    o.accept_invalid_certs = true;
    RwsClient::new(o).unwrap().joint_target().await.unwrap();
    let mut bad = options(&sim, "robotics");
    bad.ca_pem = Some(b"not a certificate".to_vec());
    match RwsClient::new(bad) {
        Err(e) => assert!(e.to_string().contains("certificate"), "{e}"),
        Ok(mut c) => assert!(c.joint_target().await.is_err()),
    }
}

#[tokio::test]
async fn wrong_password_media_types_and_mastership_are_enforced() {
    let sim = server().await;
    let e = RwsClient::new(options(&sim, "wrong"))
        .unwrap()
        .joint_target()
        .await
        .unwrap_err();
    assert!(matches!(e, RwsError::Unauthorized { .. }), "{e}");
    // A 1.0 client (no v2.0 media types) is refused with 406.
    let mut v1 = options(&sim, "robotics");
    v1.version = Version::V1;
    let e = RwsClient::new(v1)
        .unwrap()
        .joint_target()
        .await
        .unwrap_err();
    assert!(matches!(e, RwsError::Status { status: 406, .. }), "{e}");
    // A write without mastership is refused (403).
    let mut c = RwsClient::new(options(&sim, "robotics")).unwrap();
    let path = Version::V2.symbol_write("CalibStep", "done");
    let e = c
        .request(reqwest::Method::POST, &path, Some("value=3"))
        .await
        .unwrap_err();
    assert!(matches!(e, RwsError::Status { status: 403, .. }), "{e}");
    assert!(sim.counts().refused >= 2);
}

#[tokio::test]
async fn expired_sessions_and_busy_replies_are_survived() {
    let sim = server().await;
    let mut c = RwsClient::new(options(&sim, "robotics")).unwrap();
    c.joint_target().await.unwrap();
    sim.expire_sessions();
    c.joint_target().await.unwrap();
    assert_eq!(c.counts().reauthentications, 1);
    sim.busy_for(2);
    c.joint_target().await.unwrap();
    assert_eq!(c.counts().busy_backoffs, 2);
    assert_eq!(sim.counts().handshakes, 2);
}
