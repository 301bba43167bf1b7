//! The register map: turning the registers of one read into an engineering value.

use crate::config::{DataType, IndicatorConfig, WordOrder};

/// Raw value of `regs` (the value's registers, in wire order) as the configured type.
pub fn raw_value(regs: &[u16], data_type: DataType, order: WordOrder) -> Option<f64> {
    let word32 = || -> Option<u32> {
        let (hi, lo) = match order {
            WordOrder::HighFirst => (*regs.first()?, *regs.get(1)?),
            WordOrder::LowFirst => (*regs.get(1)?, *regs.first()?),
        };
        Some((u32::from(hi) << 16) | u32::from(lo))
    };
    Some(match data_type {
        DataType::U16 => f64::from(*regs.first()?),
        DataType::I16 => f64::from(*regs.first()? as i16),
        DataType::U32 => f64::from(word32()?),
        DataType::I32 => f64::from(word32()? as i32),
        DataType::F32 => f64::from(f32::from_bits(word32()?)),
    })
}

/// Registers that carry `raw` as the configured type (the inverse of [`raw_value`]; used by
/// the simulated indicator).
pub fn registers_of(raw: f64, data_type: DataType, order: WordOrder) -> Vec<u16> {
    let split = |w: u32| -> Vec<u16> {
        let (hi, lo) = ((w >> 16) as u16, w as u16);
        match order {
            WordOrder::HighFirst => vec![hi, lo],
            WordOrder::LowFirst => vec![lo, hi],
        }
    };
    match data_type {
        DataType::U16 => vec![raw.round().clamp(0.0, 65535.0) as u16],
        DataType::I16 => vec![(raw.round().clamp(-32768.0, 32767.0) as i16) as u16],
        DataType::U32 => split(raw.round().clamp(0.0, u32::MAX as f64) as u32),
        DataType::I32 => split((raw.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32) as u32),
        DataType::F32 => split((raw as f32).to_bits()),
    }
}

/// Engineering value: `raw * scale + offset`, where the scale is `10^-decimals` when the
/// configuration reads a decimal-point register.
pub fn engineering(cfg: &IndicatorConfig, raw: f64, decimals: Option<u16>) -> f64 {
    let scale = match decimals {
        Some(d) => 10f64.powi(-i32::from(d.min(9))),
        None => cfg.scale,
    };
    raw * scale + cfg.offset
}

/// Raw value that the configuration turns into `value` (for the simulator).
pub fn raw_for(cfg: &IndicatorConfig, value: f64, decimals: Option<u16>) -> f64 {
    let scale = match decimals {
        Some(d) => 10f64.powi(-i32::from(d.min(9))),
        None => cfg.scale,
    };
    (value - cfg.offset) / scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn word_orders_and_types_of_real_indicators() {
        // Omega DPF20: low word first, R0 = 0xFBF1, R1 = 0x0009 is 654321.
        assert_eq!(
            raw_value(&[0xFBF1, 0x0009], DataType::U32, WordOrder::LowFirst),
            Some(654321.0)
        );
        // Briter encoder: high word first.
        assert_eq!(
            raw_value(&[0x0001, 0xE240], DataType::U32, WordOrder::HighFirst),
            Some(123456.0)
        );
        assert_eq!(
            raw_value(&[0xFFFF, 0xFFFE], DataType::I32, WordOrder::HighFirst),
            Some(-2.0)
        );
        assert_eq!(
            raw_value(&[0xFF38], DataType::I16, WordOrder::HighFirst),
            Some(-200.0)
        );
        let f = registers_of(512.25, DataType::F32, WordOrder::LowFirst);
        assert_eq!(
            raw_value(&f, DataType::F32, WordOrder::LowFirst),
            Some(512.25)
        );
        assert_eq!(raw_value(&[1], DataType::U32, WordOrder::HighFirst), None);
        for t in [DataType::U16, DataType::I16, DataType::U32, DataType::I32] {
            for o in [WordOrder::HighFirst, WordOrder::LowFirst] {
                let v = if matches!(t, DataType::U16 | DataType::U32) {
                    4321.0
                } else {
                    -4321.0
                };
                assert_eq!(
                    raw_value(&registers_of(v, t, o), t, o),
                    Some(v),
                    "{t:?} {o:?}"
                );
            }
        }
    }
}
