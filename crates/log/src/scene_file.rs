//! A small MCAP file of JSON messages written in memory, for scenes a command writes
//! whole (the report's `scene.mcap`): one channel per topic, each with its JSON Schema.

use mcap::{WriteOptions, Writer};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::io::Cursor;

/// A scene that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("scene file: {0}")]
pub struct SceneFileError(String);

fn failed(e: impl std::fmt::Display) -> SceneFileError {
    SceneFileError(e.to_string())
}

/// The file being written.
pub struct SceneFile {
    writer: Writer<Cursor<Vec<u8>>>,
    /// Channel and next sequence number of every topic.
    channels: HashMap<String, (u16, u32)>,
}

impl SceneFile {
    pub fn new() -> Result<SceneFile, SceneFileError> {
        let writer = WriteOptions::new()
            .library(concat!("cablecal ", env!("CARGO_PKG_VERSION")))
            .create(Cursor::new(Vec::new()))
            .map_err(failed)?;
        Ok(SceneFile {
            writer,
            channels: HashMap::new(),
        })
    }

    /// `message` on `topic` at `time_ns`; the topic's channel is made with the schema
    /// `(name, JSON Schema text)` the first time.
    pub fn write<T: Serialize>(
        &mut self,
        topic: &str,
        (name, schema): (&str, &str),
        time_ns: u64,
        message: &T,
    ) -> Result<(), SceneFileError> {
        if !self.channels.contains_key(topic) {
            let sid = self
                .writer
                .add_schema(name, "jsonschema", schema.as_bytes())
                .map_err(failed)?;
            let cid = self
                .writer
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(failed)?;
            self.channels.insert(topic.to_string(), (cid, 0));
        }
        let (channel_id, sequence) = self.channels[topic];
        let data = serde_json::to_vec(message).map_err(failed)?;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(failed)?;
        self.channels
            .insert(topic.to_string(), (channel_id, sequence + 1));
        Ok(())
    }

    /// The finished file's bytes.
    pub fn finish(mut self) -> Result<Vec<u8>, SceneFileError> {
        self.writer.finish().map_err(failed)?;
        Ok(self.writer.into_inner().into_inner())
    }
}
