//! The indicator client over an in-memory duplex stream with paused time: the driver's
//! behaviour (replies, timeouts, resynchronisation, reopening) without a serial port or
//! real waiting.

use drawstring::rtu::{DeviceRequest, parse_request, read_reply};
use drawstring::{Fault, Indicator, IndicatorConfig, IndicatorFile, OpenError, Opener, TareError};
use tokio::io::{AsyncReadExt, AsyncWriteExt, DuplexStream, duplex};

/// Hands out the client ends of duplex pipes, one per open; none left is a lost port.
struct Pipes(Vec<DuplexStream>);

impl Opener for Pipes {
    type Stream = DuplexStream;

    fn open(&mut self, _cfg: &IndicatorConfig) -> Result<DuplexStream, OpenError> {
        self.0.pop().ok_or(OpenError {
            port: "memory".into(),
            reason: "no more pipes".into(),
        })
    }
}

fn config(extra: &str) -> IndicatorConfig {
    let text =
        format!("port = \"memory\"\ntype = \"u16\"\nscale = 0.1\nstale_guard = false\n{extra}");
    let file: IndicatorFile = toml::from_str(&text).unwrap();
    file.validate().unwrap()
}

/// A device that answers every read with `value` in every register asked for.
async fn device(mut end: DuplexStream, value: u16) {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 64];
    loop {
        let Ok(n) = end.read(&mut chunk).await else {
            return;
        };
        if n == 0 {
            return;
        }
        buf.extend_from_slice(&chunk[..n]);
        let (req, used) = parse_request(&buf);
        buf.drain(..used);
        if let Some(DeviceRequest::Read {
            slave,
            function,
            count,
            ..
        }) = req
        {
            let regs = vec![value; usize::from(count)];
            if end
                .write_all(&read_reply(slave, function, &regs))
                .await
                .is_err()
            {
                return;
            }
        }
    }
}

#[tokio::test(start_paused = true)]
async fn a_reply_becomes_a_scaled_reading() {
    let (client, dev) = duplex(256);
    tokio::spawn(device(dev, 5123));
    let mut ind = Indicator::with_opener(config(""), Pipes(vec![client])).unwrap();
    let r = ind.read().await.unwrap();
    assert!((r.value - 512.3).abs() < 1e-9, "{}", r.value);
    assert_eq!(r.registers, vec![5123]);
    assert_eq!(ind.faults().failed_polls(), 0);
}

#[tokio::test(start_paused = true)]
async fn a_silent_device_times_out_and_is_counted() {
    let (client, _dev) = duplex(256);
    let mut ind =
        Indicator::with_opener(config("timeout_ms = 200\n"), Pipes(vec![client])).unwrap();
    assert_eq!(ind.read().await.unwrap_err(), Fault::Timeout);
    assert_eq!(ind.faults().timeouts, 1);
    assert_eq!(ind.faults().resyncs, 1);
}

#[tokio::test(start_paused = true)]
async fn noise_before_a_reply_is_skipped_and_counted() {
    let (client, mut dev) = duplex(256);
    // Noise already waiting when the request goes out is discarded before it.
    dev.write_all(&[0x55, 0xAA, 0x00]).await.unwrap();
    tokio::spawn(device(dev, 100));
    let mut ind = Indicator::with_opener(config(""), Pipes(vec![client])).unwrap();
    let r = ind.read().await.unwrap();
    assert!((r.value - 10.0).abs() < 1e-9);
    assert_eq!(ind.faults().garbage_bytes, 3);
}

#[tokio::test(start_paused = true)]
async fn a_closed_stream_is_a_lost_port_and_the_next_poll_reopens() {
    let (first, dev1) = duplex(256);
    let (second, dev2) = duplex(256);
    drop(dev1);
    tokio::spawn(device(dev2, 42));
    // Opened in pop order: `first` now, `second` at the reopen.
    let mut ind = Indicator::with_opener(config(""), Pipes(vec![second, first])).unwrap();
    assert!(matches!(ind.read().await, Err(Fault::PortLost(_))));
    let r = ind.read().await.unwrap();
    assert!((r.value - 4.2).abs() < 1e-9);
    assert_eq!(ind.faults().port_lost, 1);
    assert_eq!(ind.faults().reopens, 1);
}

#[tokio::test(start_paused = true)]
async fn tare_without_a_tare_register_is_a_configuration_error() {
    let (client, _dev) = duplex(256);
    let mut ind = Indicator::with_opener(config(""), Pipes(vec![client])).unwrap();
    assert_eq!(ind.tare().await, Err(TareError::NotConfigured));
    assert_eq!(ind.requests(), 0, "nothing was sent");
}
