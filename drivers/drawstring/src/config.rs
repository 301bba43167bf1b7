//! The `[indicator]` table of the daemon's configuration. Key names are a contract that
//! other tools write; every key is checked at start and an error names the key.

use serde::Deserialize;

/// Serial parity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Parity {
    None,
    Even,
    Odd,
}

/// Register table: holding registers (FC03) or input registers (FC04).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Table {
    Holding,
    Input,
}

impl Table {
    /// Modbus function code that reads this table.
    pub fn function(self) -> u8 {
        match self {
            Table::Holding => 0x03,
            Table::Input => 0x04,
        }
    }
}

/// Data type of the measured value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DataType {
    U16,
    I16,
    U32,
    I32,
    F32,
}

impl DataType {
    /// Registers the type occupies.
    pub fn registers(self) -> u16 {
        match self {
            DataType::U16 | DataType::I16 => 1,
            _ => 2,
        }
    }
}

/// Order of the two 16-bit words of a 32-bit value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WordOrder {
    HighFirst,
    LowFirst,
}

/// The indicator's configuration as written in the file (all fields optional, so that a
/// missing key is reported by name rather than by serde's generic message).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IndicatorFile {
    pub port: Option<String>,
    pub baud: Option<u32>,
    pub data_bits: Option<u8>,
    pub parity: Option<String>,
    pub stop_bits: Option<u8>,
    pub slave_id: Option<u8>,
    pub table: Option<String>,
    pub address: Option<u16>,
    pub count: Option<u16>,
    #[serde(rename = "type")]
    pub data_type: Option<String>,
    pub word_order: Option<String>,
    pub scale: Option<f64>,
    pub decimals_register: Option<u16>,
    pub offset: Option<f64>,
    pub unit: Option<String>,
    pub status_register: Option<u16>,
    pub status_mask: Option<u16>,
    pub status_ok: Option<u16>,
    pub tare_register: Option<u16>,
    pub tare_value: Option<u16>,
    pub timeout_ms: Option<u64>,
    pub poll_hz: Option<f64>,
    pub resync_quiet_ms: Option<u64>,
    pub reopen_after_errors: Option<u32>,
    pub stale_guard: Option<bool>,
}

/// A validated indicator configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct IndicatorConfig {
    pub port: String,
    pub baud: u32,
    pub data_bits: u8,
    pub parity: Parity,
    pub stop_bits: u8,
    pub slave_id: u8,
    pub table: Table,
    /// 0-based wire address of the value's first register.
    pub address: u16,
    pub count: u16,
    pub data_type: DataType,
    pub word_order: WordOrder,
    pub scale: f64,
    /// Register (same table) holding the number of decimals, used instead of `scale`.
    pub decimals_register: Option<u16>,
    pub offset: f64,
    pub unit: String,
    /// Status register and validity check: valid when `status & mask == ok`.
    pub status: Option<(u16, u16, u16)>,
    /// Tare (zero) command: write `value` to holding `register` with FC06.
    pub tare: Option<(u16, u16)>,
    pub timeout_ms: u64,
    pub poll_hz: f64,
    pub resync_quiet_ms: u64,
    pub reopen_after_errors: u32,
    /// Read zero, one or two more registers (those after the block) in turn, so that the
    /// reply to a timed-out request, arriving late, has the wrong length for the next two.
    pub stale_guard: bool,
}

/// A configuration error naming the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[indicator] {key}: {message}")]
pub struct ConfigError {
    pub key: String,
    pub message: String,
}

fn err(key: &str, message: impl Into<String>) -> ConfigError {
    ConfigError {
        key: key.to_string(),
        message: message.into(),
    }
}

/// `v` must lie in `lo..=hi` (and be finite): a poll rate of 10^-30 Hz or a timeout of
/// days is a mistake, not a setting.
fn bounded(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(err(key, format!("{v} is outside {lo} to {hi}")))
    }
}

fn choice<T: Copy>(
    key: &str,
    value: Option<&str>,
    default: T,
    options: &[(&str, T)],
) -> Result<T, ConfigError> {
    let Some(v) = value else { return Ok(default) };
    options
        .iter()
        .find(|(n, _)| *n == v)
        .map(|(_, t)| *t)
        .ok_or_else(|| {
            let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
            err(
                key,
                format!("unknown value {v:?} (one of {})", names.join(", ")),
            )
        })
}

/// The serial line's settings.
struct Line {
    port: String,
    baud: u32,
    data_bits: u8,
    parity: Parity,
    stop_bits: u8,
    slave_id: u8,
}

/// Where the value is and how it reads.
struct Value {
    table: Table,
    data_type: DataType,
    word_order: WordOrder,
    count: u16,
    address: u16,
    scale: f64,
    offset: f64,
}

impl IndicatorFile {
    /// Checks every key and fills the defaults.
    pub fn validate(&self) -> Result<IndicatorConfig, ConfigError> {
        let line = self.line()?;
        let value = self.value()?;
        let status = match (self.status_register, self.status_mask) {
            (Some(r), mask) => {
                let mask = mask.unwrap_or(0xFFFF);
                Some((r, mask, self.status_ok.unwrap_or(mask) & mask))
            }
            (None, Some(_)) => return Err(err("status_mask", "needs status_register")),
            (None, None) => None,
        };
        let tare = match (self.tare_register, self.tare_value) {
            (Some(r), v) => Some((r, v.unwrap_or(1))),
            (None, Some(_)) => return Err(err("tare_value", "needs tare_register")),
            (None, None) => None,
        };
        self.check_one_block(&value, status)?;
        let timeout_ms = self.timeout_ms.unwrap_or(100);
        bounded("timeout_ms", timeout_ms as f64, 1.0, 60_000.0)?;
        let poll_hz = self.poll_hz.unwrap_or(20.0);
        bounded("poll_hz", poll_hz, 0.01, 1000.0)?;
        if let Some(q) = self.resync_quiet_ms {
            bounded("resync_quiet_ms", q as f64, 0.0, 60_000.0)?;
        }
        if let Some(n) = self.reopen_after_errors {
            bounded("reopen_after_errors", f64::from(n), 1.0, 1e6)?;
        }
        Ok(IndicatorConfig {
            port: line.port,
            baud: line.baud,
            data_bits: line.data_bits,
            parity: line.parity,
            stop_bits: line.stop_bits,
            slave_id: line.slave_id,
            table: value.table,
            address: value.address,
            count: value.count,
            data_type: value.data_type,
            word_order: value.word_order,
            scale: value.scale,
            decimals_register: self.decimals_register,
            offset: value.offset,
            unit: self.unit.clone().unwrap_or_else(|| "mm".into()),
            status,
            tare,
            timeout_ms,
            poll_hz,
            resync_quiet_ms: self.resync_quiet_ms.unwrap_or(timeout_ms.max(20)),
            reopen_after_errors: self.reopen_after_errors.unwrap_or(5),
            stale_guard: self.stale_guard.unwrap_or(true),
        })
    }

    /// The port, framing and slave address.
    fn line(&self) -> Result<Line, ConfigError> {
        let port = self
            .port
            .clone()
            .filter(|p| !p.trim().is_empty())
            .ok_or_else(|| {
                err(
                    "port",
                    "missing (the serial device path, e.g. /dev/serial/by-id/...)",
                )
            })?;
        let baud = self.baud.unwrap_or(9600);
        if baud == 0 || baud > 4_000_000 {
            return Err(err("baud", format!("{baud} is not a usable baud rate")));
        }
        let data_bits = self.data_bits.unwrap_or(8);
        if !(5..=8).contains(&data_bits) {
            return Err(err("data_bits", format!("{data_bits} (5 to 8)")));
        }
        let parities = [
            ("none", Parity::None),
            ("even", Parity::Even),
            ("odd", Parity::Odd),
        ];
        let parity = choice("parity", self.parity.as_deref(), Parity::None, &parities)?;
        let stop_bits = self.stop_bits.unwrap_or(1);
        if !(1..=2).contains(&stop_bits) {
            return Err(err("stop_bits", format!("{stop_bits} (1 or 2)")));
        }
        let slave_id = self.slave_id.unwrap_or(1);
        if !(1..=247).contains(&slave_id) {
            return Err(err(
                "slave_id",
                format!("{slave_id} (1 to 247; 0 is broadcast and never answers)"),
            ));
        }
        Ok(Line {
            port,
            baud,
            data_bits,
            parity,
            stop_bits,
            slave_id,
        })
    }

    /// The value's scale and offset: finite, the scale non-zero, and no fixed scale beside
    /// a decimal-point register.
    fn scaling(&self) -> Result<(f64, f64), ConfigError> {
        let scale = self.scale.unwrap_or(1.0);
        if !scale.is_finite() || scale == 0.0 {
            return Err(err("scale", format!("{scale} must be finite and non-zero")));
        }
        if self.scale.is_some() && self.decimals_register.is_some() {
            return Err(err(
                "decimals_register",
                "give either scale or decimals_register, not both",
            ));
        }
        let offset = self.offset.unwrap_or(0.0);
        if !offset.is_finite() {
            return Err(err("offset", "must be finite"));
        }
        Ok((scale, offset))
    }

    /// The value's table, type, registers and scaling.
    fn value(&self) -> Result<Value, ConfigError> {
        let tables = [("holding", Table::Holding), ("input", Table::Input)];
        let table = choice("table", self.table.as_deref(), Table::Holding, &tables)?;
        let types = [
            ("u16", DataType::U16),
            ("i16", DataType::I16),
            ("u32", DataType::U32),
            ("i32", DataType::I32),
            ("f32", DataType::F32),
        ];
        let data_type = choice("type", self.data_type.as_deref(), DataType::U32, &types)?;
        let orders = [
            ("high_first", WordOrder::HighFirst),
            ("low_first", WordOrder::LowFirst),
        ];
        let word_order = choice(
            "word_order",
            self.word_order.as_deref(),
            WordOrder::HighFirst,
            &orders,
        )?;
        let count = self.count.unwrap_or(data_type.registers());
        if count != data_type.registers() {
            return Err(err(
                "count",
                format!(
                    "{count} registers do not hold a {:?} (needs {})",
                    data_type,
                    data_type.registers()
                ),
            ));
        }
        let address = self.address.unwrap_or(0);
        if address.checked_add(count - 1).is_none() {
            return Err(err(
                "address",
                format!("{address} + {count} registers run past 65535"),
            ));
        }
        let (scale, offset) = self.scaling()?;
        Ok(Value {
            table,
            data_type,
            word_order,
            count,
            address,
            scale,
            offset,
        })
    }

    /// Status and decimal-point registers are read in the same request as the value, so
    /// together they must form one contiguous block.
    fn check_one_block(
        &self,
        value: &Value,
        status: Option<(u16, u16, u16)>,
    ) -> Result<(), ConfigError> {
        let (address, count) = (value.address, value.count);
        let mut regs: Vec<(u16, &str)> = (0..count).map(|k| (address + k, "address")).collect();
        if let Some((r, _, _)) = status {
            regs.push((r, "status_register"));
        }
        if let Some(r) = self.decimals_register {
            regs.push((r, "decimals_register"));
        }
        regs.sort();
        for w in regs.windows(2) {
            if w[1].0 == w[0].0 {
                return Err(err(
                    w[1].1,
                    format!("register {} is already used by {}", w[1].0, w[0].1),
                ));
            }
            if w[1].0 != w[0].0 + 1 {
                let key = if w[1].1 == "address" { w[0].1 } else { w[1].1 };
                return Err(err(
                    key,
                    "must be next to the value's registers (one contiguous read)",
                ));
            }
        }
        Ok(())
    }
}

impl IndicatorConfig {
    /// First and last register of the one read per poll (value, status, decimals).
    pub fn block(&self) -> (u16, u16) {
        let mut lo = self.address;
        let mut hi = self.address + self.count - 1;
        for r in [self.status.map(|s| s.0), self.decimals_register]
            .into_iter()
            .flatten()
        {
            lo = lo.min(r);
            hi = hi.max(r);
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(extra: &str) -> IndicatorFile {
        toml::from_str(&format!("port = \"/dev/ttyUSB0\"\n{extra}")).unwrap()
    }

    #[test]
    fn defaults_and_contract_keys() {
        let c = file("baud = 19200\nparity = \"even\"\ntable = \"input\"\naddress = 30\ntype = \"i32\"\nword_order = \"low_first\"\nscale = 0.01\nunit = \"mm\"\ntimeout_ms = 50\npoll_hz = 25").validate().unwrap();
        assert_eq!(
            (c.baud, c.parity, c.table, c.address, c.count),
            (19200, Parity::Even, Table::Input, 30, 2)
        );
        assert_eq!(
            (c.data_type, c.word_order, c.scale, c.timeout_ms),
            (DataType::I32, WordOrder::LowFirst, 0.01, 50)
        );
    }

    #[test]
    fn bad_values_name_their_key() {
        for (extra, key) in [
            ("type = \"u64\"", "type"),
            ("type = \"u16\"\ncount = 2", "count"),
            ("baud = 0", "baud"),
            ("parity = \"mark\"", "parity"),
            ("slave_id = 0", "slave_id"),
            ("poll_hz = 0", "poll_hz"),
            ("status_register = 9", "status_register"),
            ("type = \"u16\"\nstatus_register = 0", "status_register"),
        ] {
            assert_eq!(file(extra).validate().unwrap_err().key, key, "{extra}");
        }
        assert_eq!(IndicatorFile::default().validate().unwrap_err().key, "port");
        let unknown: Result<IndicatorFile, _> = toml::from_str("port = \"x\"\nbaudrate = 9600");
        assert!(unknown.unwrap_err().to_string().contains("baudrate"));
    }
}
