//! A server that is not a controller: replies far larger than any RWS reply are refused,
//! with or without a declared length, instead of being read into memory.

use abb_rws::client::{RwsClient, RwsError, RwsOptions};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// Serves one connection: reads a request, answers 200 with `head` and then `body_bytes`
/// bytes of body in 64 KiB writes (stopping when the client hangs up).
async fn hostile(head: &'static str, body_bytes: usize) -> String {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    tokio::spawn(async move {
        let (mut s, _) = listener.accept().await.unwrap();
        let mut buf = [0u8; 4096];
        let _ = s.read(&mut buf).await;
        if s.write_all(head.as_bytes()).await.is_err() {
            return;
        }
        let chunk = vec![b'x'; 65536];
        let mut sent = 0;
        while sent < body_bytes {
            if s.write_all(&chunk).await.is_err() {
                return;
            }
            sent += chunk.len();
        }
    });
    url
}

#[tokio::test]
async fn a_huge_declared_body_is_refused_before_reading() {
    let url = hostile(
        "HTTP/1.1 200 OK\r\nContent-Length: 1000000000\r\n\r\n",
        1 << 21,
    )
    .await;
    let mut c = RwsClient::new(RwsOptions::new(&url, "Default User", "robotics")).unwrap();
    let e = c.joint_target().await.unwrap_err();
    assert!(
        matches!(&e, RwsError::Transport { message, .. } if message.contains("larger than")),
        "{e}"
    );
}

#[tokio::test]
async fn an_endless_body_without_a_length_is_cut_at_the_cap() {
    let url = hostile("HTTP/1.1 200 OK\r\nConnection: close\r\n\r\n", 64 << 20).await;
    let mut c = RwsClient::new(RwsOptions::new(&url, "Default User", "robotics")).unwrap();
    let e = c.joint_target().await.unwrap_err();
    assert!(
        matches!(&e, RwsError::Transport { message, .. } if message.contains("larger than")),
        "{e}"
    );
}
