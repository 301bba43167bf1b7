//! The live view's server: the Foxglove WebSocket protocol on its own thread and runtime,
//! fed by the log writer's tap. Every logged message is offered to every client that
//! subscribed to its topic; a client too slow to take them loses messages (counted), and
//! the run never waits for a client.

use super::protocol::{self, Channel, ClientOp};
use cablecal_log::records::Topic;
use cablecal_log::writer::Tap;
use futures_util::{SinkExt, StreamExt};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use tokio::sync::{broadcast, oneshot};
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::{Message, http};

/// Messages a client may fall behind by before it loses the oldest.
const BACKLOG: usize = 4096;

/// The largest message a client may send (subscriptions are small).
const MAX_CLIENT_MESSAGE: usize = 64 * 1024;

/// One logged message, as the log holds it.
#[derive(Debug)]
struct LiveMessage {
    topic: Topic,
    log_ns: u64,
    data: Vec<u8>,
}

/// The writer's end: where the tap puts each message, and the newest one per topic (a
/// client that subscribes late is given it at once, so it sees the robot description and
/// the run without waiting for the next).
#[derive(Debug, Clone)]
pub struct LiveFeed {
    tx: broadcast::Sender<Arc<LiveMessage>>,
    latest: Arc<Mutex<HashMap<Topic, Arc<LiveMessage>>>>,
}

impl LiveFeed {
    /// A tap for [`cablecal_log::writer::LogWriter::set_tap`].
    pub fn tap(&self) -> Tap {
        let feed = self.clone();
        Box::new(move |topic, log_ns, data| feed.publish(topic, log_ns, data))
    }

    fn publish(&self, topic: Topic, log_ns: u64, data: &[u8]) {
        let m = Arc::new(LiveMessage {
            topic,
            log_ns,
            data: data.to_vec(),
        });
        if let Ok(mut latest) = self.latest.lock() {
            latest.insert(topic, m.clone());
        }
        // No client listening is not an error.
        let _ = self.tx.send(m);
    }

    fn latest(&self, topic: Topic) -> Option<Arc<LiveMessage>> {
        self.latest.lock().ok()?.get(&topic).cloned()
    }
}

/// A running live view; dropping it stops the server and closes every connection.
pub struct LiveView {
    addr: SocketAddr,
    feed: LiveFeed,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl LiveView {
    /// Listens on `addr` (port 0: a free one) and serves on a thread of its own.
    pub fn start(addr: SocketAddr, name: String) -> std::io::Result<LiveView> {
        let listener = std::net::TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let (tx, _) = broadcast::channel(BACKLOG);
        let feed = LiveFeed {
            tx,
            latest: Arc::default(),
        };
        let (stop, stopped) = oneshot::channel();
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let served = feed.clone();
        let thread = std::thread::Builder::new()
            .name("live-view".into())
            .spawn(move || runtime.block_on(serve(listener, served, name, stopped)))?;
        Ok(LiveView {
            addr,
            feed,
            stop: Some(stop),
            thread: Some(thread),
        })
    }

    /// Where it listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The feed the log writer's tap publishes into.
    pub fn feed(&self) -> LiveFeed {
        self.feed.clone()
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Every log topic as a channel: ids 1, 2, ... in [`Topic::ALL`]'s order.
fn channels() -> Vec<Channel> {
    (1..)
        .zip(Topic::ALL)
        .map(|(id, t)| {
            let (schema_name, schema) = t.schema();
            Channel {
                id,
                topic: t.name(),
                schema_name,
                schema,
            }
        })
        .collect()
}

fn channel_of(topic: Topic) -> u32 {
    Topic::ALL
        .iter()
        .position(|t| *t == topic)
        .map_or(0, |i| i as u32 + 1)
}

async fn serve(
    listener: std::net::TcpListener,
    feed: LiveFeed,
    name: String,
    mut stopped: oneshot::Receiver<()>,
) {
    let listener = match tokio::net::TcpListener::from_std(listener) {
        Ok(l) => l,
        Err(e) => return tracing::error!(error = %e, "live view: cannot listen"),
    };
    let hello = Arc::new([
        protocol::server_info(&name, &name),
        protocol::advertise(&channels()),
    ]);
    loop {
        tokio::select! {
            _ = &mut stopped => return,
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    tokio::spawn(client(stream, peer, feed.clone(), hello.clone()));
                }
                Err(e) => tracing::warn!(error = %e, "live view: accept failed"),
            },
        }
    }
}

/// The handshake: only a client that offers the Foxglove subprotocol is taken.
fn choose_subprotocol(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all(http::header::SEC_WEBSOCKET_PROTOCOL)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == protocol::SUBPROTOCOL);
    if !offered {
        let mut refusal = ErrorResponse::new(Some(format!(
            "this server speaks only the {} subprotocol",
            protocol::SUBPROTOCOL
        )));
        *refusal.status_mut() = http::StatusCode::BAD_REQUEST;
        return Err(refusal);
    }
    resp.headers_mut().insert(
        http::header::SEC_WEBSOCKET_PROTOCOL,
        http::HeaderValue::from_static(protocol::SUBPROTOCOL),
    );
    Ok(resp)
}

type Ws = tokio_tungstenite::WebSocketStream<tokio::net::TcpStream>;

async fn client(
    stream: tokio::net::TcpStream,
    peer: SocketAddr,
    feed: LiveFeed,
    hello: Arc<[String; 2]>,
) {
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE));
    let ws = match tokio_tungstenite::accept_hdr_async_with_config(
        stream,
        choose_subprotocol,
        Some(config),
    )
    .await
    {
        Ok(ws) => ws,
        Err(e) => return tracing::debug!(%peer, error = %e, "live view: handshake refused"),
    };
    tracing::info!(%peer, "live view: client connected");
    let lost = converse(ws, feed, &hello).await;
    tracing::info!(%peer, lost, "live view: client gone (messages it was too slow for: lost)");
}

/// Serves one client until it leaves; returns how many messages it was too slow for.
async fn converse(ws: Ws, feed: LiveFeed, hello: &[String; 2]) -> u64 {
    let (mut sink, mut source) = ws.split();
    let mut rx = feed.tx.subscribe();
    for text in hello {
        if sink.send(Message::text(text.as_str())).await.is_err() {
            return 0;
        }
    }
    // Channel id -> the client's subscription id.
    let mut subscribed: HashMap<u32, u32> = HashMap::new();
    let mut lost = 0;
    loop {
        let outgoing = tokio::select! {
            incoming = source.next() => match incoming {
                Some(Ok(Message::Text(text))) => answer(text.as_str(), &mut subscribed, &feed),
                Some(Ok(Message::Close(_)) | Err(_)) | None => return lost,
                Some(Ok(_)) => Vec::new(),
            },
            m = rx.recv() => match m {
                Ok(m) => frame_for(&subscribed, &m).into_iter().collect(),
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    lost += n;
                    Vec::new()
                }
                Err(broadcast::error::RecvError::Closed) => return lost,
            },
        };
        for message in outgoing {
            if sink.send(message).await.is_err() {
                return lost;
            }
        }
    }
}

fn frame_for(subscribed: &HashMap<u32, u32>, m: &LiveMessage) -> Option<Message> {
    let sub = subscribed.get(&channel_of(m.topic))?;
    Some(Message::binary(protocol::message_data(
        *sub, m.log_ns, &m.data,
    )))
}

/// What to send back for a client's text message: the newest message of each channel it
/// subscribed to, or a status naming what was wrong.
fn answer(text: &str, subscribed: &mut HashMap<u32, u32>, feed: &LiveFeed) -> Vec<Message> {
    match protocol::parse_client(text) {
        Ok(ClientOp::Subscribe(list)) => {
            let mut out = Vec::new();
            for (sub, chan) in list {
                let Some(topic) = Topic::ALL.get((chan as usize).wrapping_sub(1)).copied() else {
                    out.push(Message::text(protocol::status(
                        1,
                        &format!("no channel {chan}"),
                    )));
                    continue;
                };
                subscribed.insert(chan, sub);
                if let Some(m) = feed.latest(topic) {
                    out.extend(frame_for(subscribed, &m));
                }
            }
            out
        }
        Ok(ClientOp::Unsubscribe(ids)) => {
            subscribed.retain(|_, s| !ids.contains(s));
            Vec::new()
        }
        Ok(ClientOp::Unsupported(op)) => {
            vec![Message::text(protocol::status(
                1,
                &format!("{op}: not offered by this read-only server"),
            ))]
        }
        Err(e) => vec![Message::text(protocol::status(2, &e))],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(protocols: Option<&str>) -> Request {
        let mut r = Request::builder().uri("ws://127.0.0.1/");
        if let Some(p) = protocols {
            r = r.header(http::header::SEC_WEBSOCKET_PROTOCOL, p);
        }
        r.body(()).unwrap()
    }

    #[test]
    fn only_a_client_offering_the_foxglove_subprotocol_is_taken() {
        let taken = choose_subprotocol(
            &request(Some("other, foxglove.websocket.v1")),
            Response::new(()),
        );
        let resp = taken.unwrap();
        assert_eq!(
            resp.headers()[http::header::SEC_WEBSOCKET_PROTOCOL],
            protocol::SUBPROTOCOL
        );
        for offer in [None, Some("foxglove.websocket.v2")] {
            let refused = choose_subprotocol(&request(offer), Response::new(())).unwrap_err();
            assert_eq!(refused.status(), http::StatusCode::BAD_REQUEST);
        }
    }

    #[test]
    fn every_topic_is_a_channel_and_ids_map_back() {
        let all = channels();
        assert_eq!(all.len(), Topic::ALL.len());
        for (c, t) in all.iter().zip(Topic::ALL) {
            assert_eq!((c.topic, channel_of(t)), (t.name(), c.id));
        }
    }

    #[test]
    fn a_subscription_gets_the_newest_message_at_once_and_bad_requests_a_status() {
        let (tx, _) = broadcast::channel(4);
        let feed = LiveFeed {
            tx,
            latest: Arc::default(),
        };
        let mut tap = feed.tap();
        tap(Topic::RobotDescription, 5, b"{\"urdf\":\"\"}");
        let mut subs = HashMap::new();
        let chan = channel_of(Topic::RobotDescription);
        let sent = answer(
            &format!(r#"{{"op":"subscribe","subscriptions":[{{"id":9,"channelId":{chan}}}]}}"#),
            &mut subs,
            &feed,
        );
        assert_eq!(sent.len(), 1);
        let Message::Binary(frame) = &sent[0] else {
            panic!("{sent:?}")
        };
        assert_eq!(&frame[..5], &[1, 9, 0, 0, 0]);
        let status = answer(
            r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":999}]}"#,
            &mut subs,
            &feed,
        );
        assert!(matches!(&status[0], Message::Text(t) if t.as_str().contains("no channel 999")));
        let bad = answer("not json", &mut subs, &feed);
        assert!(matches!(&bad[0], Message::Text(t) if t.as_str().contains("\"level\":2")));
        answer(
            r#"{"op":"unsubscribe","subscriptionIds":[9]}"#,
            &mut subs,
            &feed,
        );
        assert!(subs.is_empty());
    }
}
