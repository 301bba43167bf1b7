//! The Foxglove WebSocket protocol (subprotocol `foxglove.websocket.v1`), as much of it as a
//! read-only live view needs: the server's info and its channel advertisement, the client's
//! subscribe and unsubscribe, and the binary message frame. Plain functions, no I/O.

use serde::Deserialize;
use serde_json::json;

/// The WebSocket subprotocol the server speaks; a client that does not offer it is refused.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// Opcode of a binary Message Data frame.
const MESSAGE_DATA: u8 = 0x01;

/// The most subscriptions one subscribe message may carry (there are far fewer channels).
pub const MAX_SUBSCRIPTIONS: usize = 256;

/// One advertised channel: a log topic with its JSON Schema.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub id: u32,
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: String,
}

/// The Server Info message, sent first to every client.
pub fn server_info(name: &str, session: &str) -> String {
    json!({
        "op": "serverInfo",
        "name": name,
        "capabilities": [],
        "metadata": {},
        "sessionId": session,
    })
    .to_string()
}

/// The Advertise message of `channels` (JSON messages, JSON Schema schemas).
pub fn advertise(channels: &[Channel]) -> String {
    let list: Vec<_> = channels
        .iter()
        .map(|c| {
            json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": "json",
                "schemaName": c.schema_name,
                "schema": c.schema,
                "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    json!({"op": "advertise", "channels": list}).to_string()
}

/// A Status message (0 info, 1 warning, 2 error) telling a client what was wrong.
pub fn status(level: u8, message: &str) -> String {
    json!({"op": "status", "level": level, "message": message}).to_string()
}

/// What a client asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientOp {
    /// (subscription id, channel id) pairs.
    Subscribe(Vec<(u32, u32)>),
    Unsubscribe(Vec<u32>),
    /// A well-formed operation this read-only server does not offer.
    Unsupported(String),
}

#[derive(Deserialize)]
struct Subscription {
    id: u32,
    #[serde(rename = "channelId")]
    channel_id: u32,
}

#[derive(Deserialize)]
#[serde(tag = "op")]
enum Incoming {
    #[serde(rename = "subscribe")]
    Subscribe { subscriptions: Vec<Subscription> },
    #[serde(rename = "unsubscribe")]
    Unsubscribe {
        #[serde(rename = "subscriptionIds")]
        subscription_ids: Vec<u32>,
    },
}

/// Reads a client's text message; an error names what is wrong with it.
pub fn parse_client(text: &str) -> Result<ClientOp, String> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let op = value
        .get("op")
        .and_then(|o| o.as_str())
        .ok_or("no \"op\" field")?
        .to_string();
    if op != "subscribe" && op != "unsubscribe" {
        return Ok(ClientOp::Unsupported(op));
    }
    match serde_json::from_value(value).map_err(|e| format!("{op}: {e}"))? {
        Incoming::Subscribe { subscriptions } if subscriptions.len() > MAX_SUBSCRIPTIONS => {
            Err(format!(
                "subscribe: {} subscriptions, at most {MAX_SUBSCRIPTIONS}",
                subscriptions.len()
            ))
        }
        Incoming::Subscribe { subscriptions } => Ok(ClientOp::Subscribe(
            subscriptions.iter().map(|s| (s.id, s.channel_id)).collect(),
        )),
        Incoming::Unsubscribe { subscription_ids } => Ok(ClientOp::Unsubscribe(subscription_ids)),
    }
}

/// A Message Data frame: opcode, subscription id, receive time (ns), payload; integers
/// little-endian.
pub fn message_data(subscription: u32, log_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut frame = Vec::with_capacity(13 + payload.len());
    frame.push(MESSAGE_DATA);
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&log_ns.to_le_bytes());
    frame.extend_from_slice(payload);
    frame
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_frame_is_opcode_subscription_time_payload() {
        let f = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(f[0], 1);
        assert_eq!(&f[1..5], &[7, 0, 0, 0]);
        assert_eq!(&f[5..13], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&f[13..], b"{}");
    }

    #[test]
    fn subscribe_and_unsubscribe_are_read_and_bad_ones_named() {
        let s =
            r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":1,"channelId":5}]}"#;
        assert_eq!(
            parse_client(s),
            Ok(ClientOp::Subscribe(vec![(0, 3), (1, 5)]))
        );
        let u = r#"{"op":"unsubscribe","subscriptionIds":[0]}"#;
        assert_eq!(parse_client(u), Ok(ClientOp::Unsubscribe(vec![0])));
        let other = r#"{"op":"getParameters","parameterNames":[]}"#;
        assert_eq!(
            parse_client(other),
            Ok(ClientOp::Unsupported("getParameters".into()))
        );
        assert!(parse_client("{").unwrap_err().contains("not JSON"));
        assert!(
            parse_client(r#"{"op":"subscribe"}"#)
                .unwrap_err()
                .contains("subscribe")
        );
        assert!(parse_client(r#"{"id":1}"#).unwrap_err().contains("op"));
        let many: Vec<String> = (0..300)
            .map(|i| format!(r#"{{"id":{i},"channelId":1}}"#))
            .collect();
        let big = format!(
            r#"{{"op":"subscribe","subscriptions":[{}]}}"#,
            many.join(",")
        );
        assert!(parse_client(&big).unwrap_err().contains("at most"));
    }

    #[test]
    fn advertise_lists_json_channels_with_their_schemas() {
        let c = Channel {
            id: 2,
            topic: "/tf",
            schema_name: "foxglove.FrameTransforms",
            schema: "{}".into(),
        };
        let v: serde_json::Value = serde_json::from_str(&advertise(&[c])).unwrap();
        assert_eq!(v["op"], "advertise");
        assert_eq!(v["channels"][0]["topic"], "/tf");
        assert_eq!(v["channels"][0]["encoding"], "json");
        assert_eq!(v["channels"][0]["schemaEncoding"], "jsonschema");
        let info: serde_json::Value = serde_json::from_str(&server_info("acquire", "s1")).unwrap();
        assert_eq!(
            (info["op"].as_str(), info["sessionId"].as_str()),
            (Some("serverInfo"), Some("s1"))
        );
    }
}
