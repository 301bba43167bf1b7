//! The driver against the simulated indicator and against an independent Modbus RTU slave
//! (tokio-modbus's server), all on in-process pseudo-terminals.

use drawstring::sim::{FaultRates, SimFault, SimIndicator, SimOptions, ValueSource};
use drawstring::{Fault, Indicator, IndicatorConfig, IndicatorFile};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn config(port: &str, extra: &str) -> IndicatorConfig {
    let text = format!("port = \"{port}\"\n{extra}");
    let file: IndicatorFile = toml::from_str(&text).unwrap();
    file.validate().unwrap()
}

/// A value that changes on every request: 100.00 mm plus 0.01 mm per request.
fn ramp() -> ValueSource {
    ValueSource::Function(Arc::new(|k, _| 100.0 + 0.01 * (k % 100_000) as f64))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reads_scaled_values_with_stamps_and_tares() {
    let dir = tempfile::tempdir().unwrap();
    let extra = "baud = 115200\ntype = \"i32\"\nscale = 0.01\ntimeout_ms = 200\ntare_register = 8\ntare_value = 1\nstatus_register = 2\nstatus_mask = 1";
    let cfg = config("placeholder", extra);
    let sim =
        SimIndicator::start(dir.path(), "ttySIM", cfg, SimOptions::default(), ramp()).unwrap();
    let cfg = config(sim.path().to_str().unwrap(), extra);
    let mut ind = Indicator::open(cfg).unwrap();
    for k in 0..20u64 {
        let r = ind.read().await.unwrap();
        assert_eq!(r.seq, k);
        assert!(
            (r.value - (100.0 + 0.01 * k as f64)).abs() < 1e-9,
            "{} at {k}",
            r.value
        );
        assert!(r.received.mono_ns > r.sent.mono_ns);
        assert_eq!(r.uncertainty_ns(), r.rtt_ns() / 2);
    }
    ind.tare().await.unwrap();
    assert_eq!(sim.tares(), 1);
    assert_eq!(ind.faults().failed_polls(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reads_from_an_independent_modbus_slave() {
    use tokio_modbus::prelude::*;
    use tokio_modbus::server::rtu::Server;
    #[derive(Clone)]
    struct Device;
    impl tokio_modbus::server::Service for Device {
        type Request = SlaveRequest<'static>;
        type Response = Option<Response>;
        type Exception = ExceptionCode;
        type Future = std::future::Ready<Result<Self::Response, Self::Exception>>;
        fn call(&self, req: Self::Request) -> Self::Future {
            if req.slave != 7 {
                return std::future::ready(Ok(None));
            }
            let r = match req.request {
                // Input registers 30-31: an i32 of -123456, low word first (Dacell/Omega style).
                // Registers 32 and 33 exist too (zero), as on most indicators.
                Request::ReadInputRegisters(30, n @ 2..=4) => {
                    let v = (-123_456i32) as u32;
                    let mut regs = vec![v as u16, (v >> 16) as u16, 0, 0];
                    regs.truncate(usize::from(n));
                    Ok(Some(Response::ReadInputRegisters(regs)))
                }
                Request::ReadInputRegisters(_, _) => Err(ExceptionCode::IllegalDataAddress),
                _ => Err(ExceptionCode::IllegalFunction),
            };
            std::future::ready(r)
        }
    }
    let (master, slave) = tokio_serial::SerialStream::pair().unwrap();
    let path = tokio_serial::SerialPort::name(&slave).unwrap();
    drop(slave);
    // The client opens the pty before the server starts: tokio-modbus's server stops at the
    // first read error, which a pty master with no slave open would give it.
    let extra = "slave_id = 7\ntable = \"input\"\naddress = 30\ntype = \"i32\"\nword_order = \"low_first\"\nscale = 0.001\ntimeout_ms = 500";
    let mut ind = Indicator::open(config(&path, extra)).unwrap();
    let server = Server::new(master);
    tokio::spawn(async move { server.serve_forever(Device).await });
    for _ in 0..5 {
        let r = ind.read().await.unwrap();
        assert!((r.value + 123.456).abs() < 1e-9, "{}", r.value);
    }
    assert_eq!(ind.faults().failed_polls(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ten_thousand_faulty_polls_never_give_a_wrong_value() {
    let dir = tempfile::tempdir().unwrap();
    let extra =
        "baud = 115200\ntype = \"u32\"\nscale = 0.01\ntimeout_ms = 10\nresync_quiet_ms = 12";
    let cfg = config("placeholder", extra);
    let opts = SimOptions {
        latency: Duration::ZERO,
        wire_timing: false,
        faults: FaultRates {
            garbage: 0.01,
            bad_crc: 0.01,
            no_reply: 0.01,
            late_reply: 0.01,
            exception: 0.01,
            vanish: 0.0,
        },
        late_by: Duration::from_millis(4),
        seed: 99,
        ..SimOptions::default()
    };
    let sim = SimIndicator::start(dir.path(), "ttySIM", cfg, opts, ramp()).unwrap();
    let mut ind = Indicator::open(config(sim.path().to_str().unwrap(), extra)).unwrap();
    let mut readings = Vec::new();
    for _ in 0..10_000 {
        if let Ok(r) = ind.read().await {
            readings.push(r);
        }
    }
    let served = sim.served();
    assert_eq!(ind.requests(), 10_000);
    assert_eq!(served.len(), 10_000, "every request reached the device");
    let mut wrong = 0;
    for r in &readings {
        let s = &served[r.seq as usize];
        if s.registers.as_deref() != Some(&r.registers[..]) {
            wrong += 1;
            let near: Vec<String> = served
                [(r.seq as usize).saturating_sub(3)..(r.seq as usize + 3).min(served.len())]
                .iter()
                .map(|x| format!("#{} {:?} {:?}", x.index, x.registers, x.fault))
                .collect();
            eprintln!(
                "reading seq {} regs {:?}; served around: {}",
                r.seq,
                r.registers,
                near.join(" | ")
            );
        }
    }
    assert_eq!(wrong, 0, "readings attributed to the wrong request");
    let count = |k: SimFault| served.iter().filter(|s| s.fault == Some(k)).count() as u64;
    let f = ind.faults();
    let injected = served.iter().filter(|s| s.fault.is_some()).count();
    assert!(
        (350..=650).contains(&injected),
        "about 5% faulted: {injected}"
    );
    assert_eq!(f.bad_crc, count(SimFault::BadCrc));
    assert_eq!(f.exceptions, count(SimFault::Exception));
    // A missing reply always times out. A late one does too, unless the client was itself
    // held up past its deadline; then the reply is read in time and is the right answer.
    assert!(f.timeouts >= count(SimFault::NoReply), "{f:?}");
    assert!(
        f.timeouts <= count(SimFault::NoReply) + count(SimFault::LateReply) + 50,
        "{f:?}"
    );
    assert!(f.garbage_events >= count(SimFault::Garbage), "{f:?}");
    // Every poll either gave a reading or counted a fault.
    assert_eq!(readings.len() as u64 + f.failed_polls(), 10_000, "{f:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readings_resume_within_a_second_after_the_port_returns() {
    let dir = tempfile::tempdir().unwrap();
    let extra = "baud = 115200\ntimeout_ms = 50";
    let cfg = config("placeholder", extra);
    let sim = SimIndicator::start(
        dir.path(),
        "ttyUSB-by-id",
        cfg,
        SimOptions::default(),
        ramp(),
    )
    .unwrap();
    let mut ind = Indicator::open(config(sim.path().to_str().unwrap(), extra)).unwrap();
    ind.read().await.unwrap();
    sim.vanish(Duration::from_millis(700));
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut lost = false;
    let resumed = loop {
        assert!(
            Instant::now() < deadline,
            "no reading 10 s after the port vanished"
        );
        match ind.read().await {
            Ok(r) if lost => break r,
            Ok(_) => {}
            Err(Fault::PortLost(_)) => lost = true,
            Err(_) => {}
        }
    };
    let back = *sim.returns().first().expect("the port came back");
    let received = Instant::now();
    assert!(
        received.duration_since(back) < Duration::from_secs(1),
        "resumed {:?} after return",
        received.duration_since(back)
    );
    assert!(resumed.value > 0.0);
    assert!(
        ind.faults().port_lost >= 1 && ind.faults().reopens >= 1,
        "{:?}",
        ind.faults()
    );
}

#[test]
fn a_missing_port_is_named() {
    let cfg = config("/dev/serial/by-id/usb-no-such-adapter", "");
    let err = Indicator::open(cfg).unwrap_err().to_string();
    assert!(
        err.contains("/dev/serial/by-id/usb-no-such-adapter"),
        "{err}"
    );
}
