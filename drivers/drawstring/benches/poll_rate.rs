//! Poll rate against the simulated indicator, reading two registers, as a ratio to the
//! theoretical wire limit (request and reply on the wire, two 3.5-character gaps and the
//! device latency): `cargo bench -p drawstring --bench poll_rate`. Prints the median over
//! five runs of 200 polls per baud rate.

use drawstring::sim::{SimIndicator, SimOptions, ValueSource};
use drawstring::timing::min_cycle;
use drawstring::{Indicator, IndicatorFile};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn config(port: &str, baud: u32, guard: bool) -> drawstring::IndicatorConfig {
    IndicatorFile {
        port: Some(port.into()),
        baud: Some(baud),
        data_type: Some("u32".into()),
        timeout_ms: Some(500),
        stale_guard: Some(guard),
        ..Default::default()
    }
    .validate()
    .expect("valid configuration")
}

fn main() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let latency = Duration::from_millis(2);
    for (baud, guard) in [
        (9600u32, false),
        (115_200, false),
        (9600, true),
        (115_200, true),
    ] {
        let dir = tempfile::tempdir().expect("temp dir");
        let opts = SimOptions {
            latency,
            ..SimOptions::default()
        };
        let source = ValueSource::Function(Arc::new(|k, _| k as f64));
        let sim = SimIndicator::start(
            dir.path(),
            "ttyBENCH",
            config("x", baud, guard),
            opts,
            source,
        )
        .expect("simulator");
        let cfg = config(sim.path().to_str().expect("utf-8 path"), baud, guard);
        // With the stale guard the reads cycle through 2, 3 and 4 registers.
        let cycle = if guard {
            (min_cycle(&cfg, 2, latency)
                + min_cycle(&cfg, 3, latency)
                + min_cycle(&cfg, 4, latency))
                / 3
        } else {
            min_cycle(&cfg, 2, latency)
        };
        let limit = 1.0 / cycle.as_secs_f64();
        let polls = if baud < 19200 { 100 } else { 200 };
        let mut ratios: Vec<f64> = rt.block_on(async {
            let mut ind = Indicator::open(cfg).expect("open");
            ind.read().await.expect("first read");
            let mut out = Vec::new();
            for _ in 0..5 {
                let start = Instant::now();
                for _ in 0..polls {
                    ind.read().await.expect("read");
                }
                let rate = polls as f64 / start.elapsed().as_secs_f64();
                out.push(rate / limit);
            }
            out
        });
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        println!(
            "poll_rate/{baud}_baud/{}: {:.1} Hz, wire limit {:.1} Hz (latency {} ms), ratio {:.3} (runs: {})",
            if guard {
                "2_registers_with_stale_guard"
            } else {
                "2_registers"
            },
            median * limit,
            limit,
            latency.as_millis(),
            median,
            ratios
                .iter()
                .map(|r| format!("{r:.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
}
