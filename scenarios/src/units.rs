//! Quantities with optional unit suffixes, converted to SI — on the command line and in scene
//! files alike.
//!
//! `26.2GPa`, `500 MPa`, `2e9` (Pa assumed); `0.2mm`, `150um`, `1.5e-4` (m assumed);
//! `2.5 g/cm3`, `2500` (kg/m³ assumed). Every conversion is reported, so the user sees what
//! was assumed: the CLI prints the notes, scene files collect them ([`take_notes`]).

use std::fmt;

/// Physical dimension of a flag's value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimension {
    Pressure,
    Length,
    Density,
    /// 1/s
    Rate,
    /// radians
    Angle,
    Dimensionless,
}

impl Dimension {
    pub fn si_unit(&self) -> &'static str {
        match self {
            Dimension::Pressure => "Pa",
            Dimension::Length => "m",
            Dimension::Density => "kg/m³",
            Dimension::Rate => "1/s",
            Dimension::Angle => "rad",
            Dimension::Dimensionless => "",
        }
    }

    /// The suffixes and their scale to SI (longest match first where one ends another).
    fn suffixes(&self) -> &'static [(&'static str, Scale)] {
        use Scale::{Decimal, Factor};
        match self {
            Dimension::Pressure => &[("GPa", Decimal(9)), ("MPa", Decimal(6)), ("kPa", Decimal(3)), ("Pa", Decimal(0))],
            Dimension::Length => &[
                ("km", Decimal(3)),
                ("mm", Decimal(-3)),
                ("cm", Decimal(-2)),
                ("um", Decimal(-6)),
                ("µm", Decimal(-6)),
                ("nm", Decimal(-9)),
                ("m", Decimal(0)),
            ],
            Dimension::Density => {
                &[("g/cm3", Decimal(3)), ("g/cm³", Decimal(3)), ("kg/m3", Decimal(0)), ("kg/m³", Decimal(0))]
            }
            Dimension::Rate => &[("1/s", Decimal(0)), ("/s", Decimal(0))],
            Dimension::Angle => &[
                ("deg", Factor(std::f64::consts::PI / 180.0)),
                ("°", Factor(std::f64::consts::PI / 180.0)),
                ("rad", Decimal(0)),
            ],
            Dimension::Dimensionless => &[],
        }
    }
}

/// How a unit suffix scales its number to SI.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Scale {
    /// a power of ten: the decimal exponent is shifted, so the SI value is the double nearest
    /// the decimal the user wrote (`0.07mm` is 7e-5 m exactly as `7e-5` reads, not
    /// `0.07 × 1e-3 = 7.000000000000001e-5`)
    Decimal(i32),
    /// any other factor (degrees to radians): one rounded multiplication
    Factor(f64),
}

impl Scale {
    /// `number` (the text before the suffix, already known to parse as `value`) in SI.
    fn apply(self, number: &str, value: f64) -> f64 {
        match self {
            Scale::Factor(f) => value * f,
            Scale::Decimal(0) => value,
            Scale::Decimal(shift) => {
                let (mantissa, exponent) = match number.find(['e', 'E']) {
                    Some(at) => (&number[..at], number[at + 1..].parse::<i32>().ok()),
                    None => (number, Some(0)),
                };
                // inf, NaN or an exponent out of i32: the plain product (validation rejects them)
                exponent
                    .and_then(|e| e.checked_add(shift))
                    .and_then(|e| format!("{mantissa}e{e}").parse::<f64>().ok())
                    .unwrap_or(value * 10f64.powi(shift))
            }
        }
    }
}

/// A parsed value: SI number plus a note of the conversion applied.
#[derive(Clone, Debug, PartialEq)]
pub struct Quantity {
    pub si: f64,
    pub note: String,
}

#[derive(Debug, PartialEq)]
pub struct UnitError(pub String);

impl fmt::Display for UnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Parse `text` as a quantity of `dim`; a bare number is taken as SI.
pub fn parse_quantity(text: &str, dim: Dimension) -> Result<Quantity, UnitError> {
    let t = text.trim();
    for (suffix, scale) in dim.suffixes() {
        if let Some(number) = t.strip_suffix(suffix) {
            let n = number.trim();
            if let Ok(v) = n.parse::<f64>() {
                let si = scale.apply(n, v);
                return Ok(Quantity { si, note: format!("{t} = {si:e} {}", dim.si_unit()) });
            }
        }
    }
    match t.parse::<f64>() {
        Ok(v) => Ok(Quantity {
            si: v,
            note: if dim == Dimension::Dimensionless {
                String::new()
            } else {
                format!("{t} taken as {v:e} {} (SI, no unit given)", dim.si_unit())
            },
        }),
        Err(_) => {
            let units: Vec<&str> = dim.suffixes().iter().map(|s| s.0).collect();
            Err(UnitError(if units.is_empty() {
                format!("'{t}' is not a number")
            } else {
                format!("'{t}' is not a number with an optional unit ({})", units.join(", "))
            }))
        }
    }
}

thread_local! {
    static NOTES: std::cell::RefCell<Vec<String>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The unit conversions made while deserialising scene values on this thread since the last
/// call (e.g. `"100 MPa" = 1e8 Pa`).
pub fn take_notes() -> Vec<String> {
    NOTES.with(|n| std::mem::take(&mut *n.borrow_mut()))
}

/// Parse a scene value of dimension `dim`: a number (SI) or a string with a unit suffix.
/// Conversions from suffixed strings are recorded for [`take_notes`].
pub fn value_from_toml(v: &toml::Value, dim: Dimension) -> Result<f64, String> {
    match v {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::String(s) => {
            let q = parse_quantity(s, dim).map_err(|e| e.0)?;
            NOTES.with(|n| n.borrow_mut().push(q.note));
            Ok(q.si)
        }
        other => Err(format!(
            "expected a number{} , got {}",
            if dim == Dimension::Dimensionless {
                String::new()
            } else {
                format!(" in {} or a string with a unit", dim.si_unit())
            },
            other.type_str()
        )),
    }
}

/// serde `deserialize_with` helpers: a number (SI) or a string with a unit.
pub mod serde_si {
    use super::{parse_quantity, Dimension, NOTES};
    use serde::de::{self, Deserializer, Visitor};

    struct Si(Dimension);

    impl Visitor<'_> for Si {
        type Value = f64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "a number in {} or a string with a unit", self.0.si_unit())
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
            Ok(v)
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
            let q = parse_quantity(v, self.0).map_err(|e| E::custom(e.0))?;
            NOTES.with(|n| n.borrow_mut().push(q.note));
            Ok(q.si)
        }
    }

    fn si<'de, D: Deserializer<'de>>(d: D, dim: Dimension) -> Result<f64, D::Error> {
        d.deserialize_any(Si(dim))
    }

    pub fn pressure<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        si(d, Dimension::Pressure)
    }
    pub fn length<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        si(d, Dimension::Length)
    }
    pub fn density<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        si(d, Dimension::Density)
    }
    pub fn rate<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        si(d, Dimension::Rate)
    }
    pub fn pressure_opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        si(d, Dimension::Pressure).map(Some)
    }
    pub fn pressures<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
        struct Many;
        impl<'de> Visitor<'de> for Many {
            type Value = Vec<f64>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of pressures (numbers in Pa or strings with a unit)")
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<f64>, A::Error> {
                #[derive(serde::Deserialize)]
                struct P(#[serde(deserialize_with = "pressure")] f64);
                let mut v = Vec::new();
                while let Some(P(x)) = seq.next_element()? {
                    v.push(x);
                }
                Ok(v)
            }
        }
        d.deserialize_seq(Many).map(Some)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffixes_convert_to_si() {
        assert_eq!(parse_quantity("26.2GPa", Dimension::Pressure).unwrap().si, 26.2e9);
        assert_eq!(parse_quantity("500 MPa", Dimension::Pressure).unwrap().si, 500e6);
        assert_eq!(parse_quantity("0.2mm", Dimension::Length).unwrap().si, 0.2e-3);
        assert_eq!(parse_quantity("150um", Dimension::Length).unwrap().si, 150e-6);
        assert_eq!(parse_quantity("1.5e-4", Dimension::Length).unwrap().si, 1.5e-4);
        assert!(parse_quantity("1.5e-4", Dimension::Length).unwrap().note.contains("SI"));
        assert!(parse_quantity("abc", Dimension::Pressure).is_err());
        assert!(parse_quantity("3 furlongs", Dimension::Length).is_err());
    }

    /// A decimal with a power-of-ten unit converts to the double nearest the decimal in SI —
    /// the value the same number written in SI reads as — where a rounded product or
    /// quotient can be an ulp off (0.07 × 1e-3 = 7.000000000000001e-5).
    #[test]
    fn a_decimal_with_a_power_of_ten_unit_is_the_nearest_double_to_its_si_value() {
        let cases = [
            ("0.07mm", "7e-5", Dimension::Length),
            ("0.0105mm", "1.05e-5", Dimension::Length),
            ("1.5e-1mm", "1.5e-4", Dimension::Length),
            ("2.5E+2 um", "2.5e-4", Dimension::Length),
            ("0.3 nm", "3e-10", Dimension::Length),
            ("26.2GPa", "26.2e9", Dimension::Pressure),
            ("0.1 kPa", "100", Dimension::Pressure),
            ("2.5 g/cm3", "2500", Dimension::Density),
            ("-0.07mm", "-7e-5", Dimension::Length),
        ];
        for (text, si, dim) in cases {
            assert_eq!(parse_quantity(text, dim).unwrap().si, si.parse::<f64>().unwrap(), "{text}");
        }
        // the old rounded quotient was an ulp off on the first case: the test can fail
        assert_ne!(0.07 / 1000.0, 7e-5);
        // many decimals: mantissas 0.001 … 9.999 with every prefix
        for m in 1..10_000u32 {
            let mantissa = format!("{}.{:03}", m / 1000, m % 1000);
            for (suffix, e) in [("mm", -3), ("um", -6), ("nm", -9), ("GPa", 9), ("MPa", 6), ("kPa", 3)] {
                let dim = if suffix.ends_with("Pa") { Dimension::Pressure } else { Dimension::Length };
                let expected: f64 = format!("{mantissa}e{e}").parse().unwrap();
                assert_eq!(
                    parse_quantity(&format!("{mantissa}{suffix}"), dim).unwrap().si,
                    expected,
                    "{mantissa}{suffix}"
                );
            }
        }
        // not finite: the plain value, for the validation to reject
        assert!(parse_quantity("inf mm", Dimension::Length).unwrap().si.is_infinite());
        assert!(parse_quantity("NaN mm", Dimension::Length).unwrap().si.is_nan());
        assert_eq!(parse_quantity("30deg", Dimension::Angle).unwrap().si, 30.0 * std::f64::consts::PI / 180.0);
    }
}
