//! Commissioning commands a technician runs first at the cell: read the indicator N times
//! (or tare it), and run the simulated indicator standalone.

use crate::error::AcquireError;
use drawstring::reading::rfc3339;
use drawstring::sim::{SimIndicator, SimOptions, ValueSource};
use drawstring::{FaultCounts, Indicator, IndicatorConfig};
use std::future::Future;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What a commissioning run achieved.
#[derive(Debug, Clone, PartialEq)]
pub struct IndicatorSummary {
    pub readings: u64,
    pub polls: u64,
    pub seconds: f64,
    pub faults: FaultCounts,
}

impl IndicatorSummary {
    pub fn rate_hz(&self) -> f64 {
        if self.seconds > 0.0 {
            self.readings as f64 / self.seconds
        } else {
            0.0
        }
    }

    pub fn describe(&self) -> String {
        let f = &self.faults;
        format!(
            "{} readings from {} polls in {:.3} s ({:.1} Hz); faults: timeouts {}, bad CRC {}, exceptions {}, invalid status {}, port lost {}, reopens {}, garbage {} bytes in {} replies, resyncs {}",
            self.readings,
            self.polls,
            self.seconds,
            self.rate_hz(),
            f.timeouts,
            f.bad_crc,
            f.exceptions,
            f.invalid_status,
            f.port_lost,
            f.reopens,
            f.garbage_bytes,
            f.garbage_events,
            f.resyncs
        )
    }
}

/// One reading as a JSON line: `{"t_wall", "t_mono_ns", "value", "unit", "rtt_ms"}`; the
/// times are the sample time (midpoint of request and reply).
pub fn reading_json(r: &drawstring::Reading, unit: &str) -> String {
    let s = r.sample();
    serde_json::json!({
        "t_wall": rfc3339(s.wall_ns),
        "t_mono_ns": s.mono_ns,
        "value": r.value,
        "unit": unit,
        "rtt_ms": r.rtt_ns() as f64 / 1e6,
    })
    .to_string()
}

/// Polls the indicator `count` times at the configured rate, printing each reading to
/// `out`, until done or `shutdown` resolves.
pub async fn read_indicator(
    cfg: IndicatorConfig,
    count: u64,
    json: bool,
    out: &mut (dyn Write + Send),
    shutdown: impl Future<Output = ()>,
) -> Result<IndicatorSummary, AcquireError> {
    let unit = cfg.unit.clone();
    let period = Duration::from_secs_f64(1.0 / cfg.poll_hz);
    let mut ind = Indicator::open(cfg).map_err(AcquireError::other)?;
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let start = Instant::now();
    let mut readings = 0;
    let mut polls = 0;
    tokio::pin!(shutdown);
    while polls < count {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = ticker.tick() => {}
        }
        polls += 1;
        match ind.read().await {
            Ok(r) => {
                readings += 1;
                if json {
                    writeln!(out, "{}", reading_json(&r, &unit))?;
                } else {
                    let s = r.sample();
                    writeln!(
                        out,
                        "{}  {:>12.4} {unit}  rtt {:.2} ms",
                        rfc3339(s.wall_ns),
                        r.value,
                        r.rtt_ns() as f64 / 1e6
                    )?;
                }
            }
            Err(fault) => {
                if !json {
                    writeln!(out, "fault: {fault}")?;
                }
            }
        }
    }
    Ok(IndicatorSummary {
        readings,
        polls,
        seconds: start.elapsed().as_secs_f64(),
        faults: ind.faults(),
    })
}

/// Sends the configured tare command.
pub async fn tare_indicator(cfg: IndicatorConfig) -> Result<(), AcquireError> {
    if cfg.tare.is_none() {
        return Err(AcquireError::message(
            "no tare command configured (tare_register, tare_value in [indicator])",
        ));
    }
    let mut ind = Indicator::open(cfg).map_err(AcquireError::other)?;
    ind.tare().await.map_err(AcquireError::other)?;
    Ok(())
}

/// Runs the simulated indicator until `shutdown` resolves; `ready` gets its port path.
/// The value is a slow oscillation around 500 mm, so that every poll sees a new value.
pub async fn run_sim_indicator(
    cfg: IndicatorConfig,
    dir: &Path,
    ready: impl FnOnce(&Path),
    shutdown: impl Future<Output = ()>,
) -> Result<(), AcquireError> {
    let source = ValueSource::Function(Arc::new(|_, t: Duration| {
        500.0 + 50.0 * (0.5 * t.as_secs_f64()).sin()
    }));
    let sim = SimIndicator::start(dir, "ttySIM0", cfg, SimOptions::default(), source)?;
    ready(sim.path());
    shutdown.await;
    sim.stop();
    Ok(())
}

/// What `acquire robot` saw.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSummary {
    pub messages: u64,
    pub seconds: f64,
    pub stats: abb_egm::RecvStats,
}

impl RobotSummary {
    pub fn describe(&self) -> String {
        let s = &self.stats;
        format!(
            "{} EGM messages in {:.3} s ({:.1} Hz); sequence: {} lost in {} gaps, {} restarts; refused: {} from other addresses, {} malformed, {} oversized, {} repeated",
            self.messages,
            self.seconds,
            if self.seconds > 0.0 {
                self.messages as f64 / self.seconds
            } else {
                0.0
            },
            s.seq.lost,
            s.seq.gaps,
            s.seq.resets,
            s.wrong_source,
            s.malformed,
            s.oversized,
            s.stale
        )
    }
}

/// One EGM message as a JSON line: `{"t_wall", "t_mono_ns", "seq", "joints_deg", "robot_time_s"}`.
pub fn egm_json(r: &abb_egm::Received) -> String {
    serde_json::json!({
        "t_wall": rfc3339(r.received.wall_ns),
        "t_mono_ns": r.received.mono_ns,
        "seq": r.sample.seqno,
        "joints_deg": r.sample.joints_deg,
        "robot_time_s": r.sample.robot_time_s,
    })
    .to_string()
}

/// Listens to the EGM stream and prints `count` messages.
pub async fn read_robot(
    cfg: &super::config::RobotConfig,
    count: u64,
    json: bool,
    out: &mut (dyn Write + Send),
    shutdown: impl Future<Output = ()>,
) -> Result<RobotSummary, AcquireError> {
    let mut rx = abb_egm::EgmReceiver::bind(cfg.egm_bind, cfg.controller)
        .await
        .map_err(|e| {
            AcquireError::failed(format!("cannot listen for EGM on {}", cfg.egm_bind), e)
        })?;
    let start = Instant::now();
    let mut messages = 0;
    tokio::pin!(shutdown);
    while messages < count {
        let r = tokio::select! {
            _ = &mut shutdown => break,
            r = tokio::time::timeout(Duration::from_secs(5), rx.recv()) => r,
        };
        let r = match r {
            Ok(r) => r.map_err(AcquireError::other)?,
            Err(_) => {
                return Err(AcquireError::message(format!(
                    "no EGM message from {} on {} within 5 s (is the stream started, and the UDP device pointed here?)",
                    cfg.controller, cfg.egm_bind
                )));
            }
        };
        messages += 1;
        if json {
            writeln!(out, "{}", egm_json(&r))?;
        } else {
            let q: Vec<String> = r
                .sample
                .joints_deg
                .iter()
                .map(|v| format!("{v:9.4}"))
                .collect();
            writeln!(
                out,
                "{}  seq {:>8}  [{}] deg",
                rfc3339(r.received.wall_ns),
                r.sample.seqno,
                q.join(" ")
            )?;
        }
    }
    Ok(RobotSummary {
        messages,
        seconds: start.elapsed().as_secs_f64(),
        stats: rx.stats(),
    })
}

/// Reads the joint target once over RWS (1.0 or 2.0, as configured) and logs out.
pub async fn read_rws_joints(
    cfg: &super::config::RobotConfig,
    password: &str,
) -> Result<Vec<f64>, AcquireError> {
    let url = cfg
        .rws_url
        .as_deref()
        .ok_or_else(|| AcquireError::message("no rws_url"))?;
    let opts = cfg
        .rws_options(url, password)
        .map_err(AcquireError::other)?;
    let mut client = abb_rws::client::RwsClient::new(opts).map_err(AcquireError::other)?;
    let q = client.joint_target().await;
    let _ = client.logout().await;
    q.map_err(AcquireError::other)
}
