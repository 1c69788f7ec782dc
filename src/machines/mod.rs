//! Machines the service remembers: a rotor system with its declared uncertainty, its sensors
//! and tags, and the measurements taken on it, each diagnosed against the machine's model and
//! its healthy references (the model-based verdict of [`crate::assessment`]) and kept with
//! its report. No HTTP here: the service and the command line both build on it.

mod measurement;
mod postgres;
mod sqlite;
mod store;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use unicode_normalization::UnicodeNormalization;

use crate::model::{RotorSystem, preset};
use crate::simulation::{Channel, Direction};

pub use measurement::{
    MAX_REFERENCES_USED, MeasurementInput, ReferenceMark, StoredMeasurement, TachRecord,
    diagnose_against_machine, pick_references,
};
pub use store::{
    Added, EVIDENCE_LOOKBACK, MachineStore, MeasurementQuery, MeasurementSummary, TrendPoint,
    Written, evidence_of, sensor_evidence, verdict_figures,
};

/// Most sensors a machine has.
pub const MAX_SENSORS: usize = 32;
/// Most tags a machine has, and the longest tag key or value and machine or sensor name.
pub const MAX_TAGS: usize = 32;
pub const MAX_NAME_LENGTH: usize = 100;

/// One sensor of a machine: a displacement probe at a node, in one direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Its name on the machine, unique there (`7y`, `lp-fan-vertical`).
    #[schema(schema_with = schema::sensor_name)]
    pub name: String,
    /// The model node it measures.
    pub node: u32,
    /// `x` horizontal or `y` vertical.
    pub direction: Direction,
    /// Its sample rate, Hz: a measurement that gives none, or a file that carries none, takes it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(exclusive_minimum = 0.0)]
    pub sample_rate_hz: Option<f64>,
    /// The unit of its samples: `m` (default), `mm` or `um` (µm). Only displacement: the
    /// verdict compares a measurement with simulated displacements, and a velocity or
    /// acceleration record would need integrating first, which is refused rather than guessed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<String>,
}

impl Sensor {
    /// The channel of the model it reads.
    pub fn channel(&self) -> Channel {
        Channel {
            node: self.node,
            direction: self.direction,
        }
    }

    /// Metres per unit of its samples.
    pub fn metres_per_unit(&self) -> Result<f64, String> {
        match self.units.as_deref().unwrap_or("m") {
            "m" => Ok(1.0),
            "mm" => Ok(1e-3),
            "um" | "µm" => Ok(1e-6),
            velocity @ ("m/s" | "mm/s" | "in/s") => Err(format!(
                "{velocity:?} is a velocity; only displacement sensors (m, mm, um) are diagnosed: integrate the record to displacement first"
            )),
            acceleration @ ("m/s2" | "m/s^2" | "g") => Err(format!(
                "{acceleration:?} is an acceleration; only displacement sensors (m, mm, um) are diagnosed: integrate the record twice to displacement first"
            )),
            other => Err(format!(
                "unknown unit {other:?}; give m, mm or um (displacement)"
            )),
        }
    }
}

/// A speed range, rpm, both ends included.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SpeedRange {
    /// Lowest speed, rpm.
    #[schema(exclusive_minimum = 0.0)]
    pub min_rpm: f64,
    /// Highest speed, rpm.
    #[schema(exclusive_minimum = 0.0)]
    pub max_rpm: f64,
}

/// Where the machine runs: a measurement whose speeds (given, or estimated) lie outside is
/// refused.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct OperatingRange {
    /// The LP rotor's range (N1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n1: Option<SpeedRange>,
    /// The HP rotor's range (N2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n2: Option<SpeedRange>,
}

impl OperatingRange {
    /// Why speeds (N1, N2, rpm) are outside the range, naming the field, if they are.
    pub fn refusal(&self, [n1, n2]: [f64; 2]) -> Option<(&'static str, String)> {
        for (field, rpm, range) in [("n1_rpm", n1, self.n1), ("n2_rpm", n2, self.n2)] {
            if let Some(range) = range
                && !(range.min_rpm..=range.max_rpm).contains(&rpm)
            {
                return Some((
                    field,
                    format!(
                        "{rpm:.1} rpm is outside the machine's range {:.1}–{:.1} rpm",
                        range.min_rpm, range.max_rpm
                    ),
                ));
            }
        }
        None
    }
}

/// What a machine is, as it is created or replaced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MachineSpec {
    /// A human name, unique among the machines (`rig-3`, `engine 1207 test cell B`).
    #[schema(schema_with = schema::machine_name)]
    pub name: String,
    /// The rotor system as a preset name (`dual-rotor-rig`), with the preset's uncertainty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// The rotor system itself, with its declared `uncertainty`; instead of `preset`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub system: Option<RotorSystem>,
    /// Its sensors, at least one, each name unique.
    #[schema(min_items = 1, max_items = 32)]
    pub sensors: Vec<Sensor>,
    /// Free-form tags: site, fleet, serial number.
    #[serde(default)]
    #[schema(schema_with = schema::tags)]
    pub tags: BTreeMap<String, String>,
    /// Where it runs; none, and any speeds are taken.
    #[serde(default)]
    pub operating_range: OperatingRange,
}

/// Why a machine is refused: the field at fault and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct MachineError {
    pub field: String,
    pub reason: String,
}

impl MachineError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

impl MachineSpec {
    /// The rotor system, from the preset or as given.
    pub fn rotor_system(&self) -> Result<RotorSystem, MachineError> {
        match (&self.preset, &self.system) {
            (Some(name), None) => preset(name).ok_or_else(|| {
                MachineError::new("preset", format!("there is no preset named {name:?}"))
            }),
            (None, Some(system)) => Ok(system.clone()),
            _ => Err(MachineError::new(
                "preset",
                "give exactly one of preset and system",
            )),
        }
    }

    /// Checks the machine: its name, tags and sensors, its system for a model-based verdict
    /// (two rotors, a rub limiter, every sensor's node), and its range.
    pub fn check(&self) -> Result<RotorSystem, MachineError> {
        check_name("name", &self.name)?;
        if self.tags.len() > MAX_TAGS {
            return Err(MachineError::new(
                "tags",
                format!("{} tags; at most {MAX_TAGS}", self.tags.len()),
            ));
        }
        for (key, value) in &self.tags {
            check_name(&format!("tags.{key}"), key)?;
            check_characters(&format!("tags.{key}"), value)?;
            if value.chars().count() > MAX_NAME_LENGTH {
                return Err(MachineError::new(
                    format!("tags.{key}"),
                    format!("at most {MAX_NAME_LENGTH} characters"),
                ));
            }
        }
        let system = self.rotor_system()?;
        self.check_sensors(&system)?;
        for (field, range) in [
            ("operating_range.n1", self.operating_range.n1),
            ("operating_range.n2", self.operating_range.n2),
        ] {
            if let Some(r) = range
                && !(r.min_rpm.is_finite() && r.min_rpm > 0.0 && r.max_rpm >= r.min_rpm)
            {
                return Err(MachineError::new(
                    field,
                    format!(
                        "min_rpm must be positive and at most max_rpm, got {}–{}",
                        r.min_rpm, r.max_rpm
                    ),
                ));
            }
        }
        Ok(system)
    }

    fn check_sensors(&self, system: &RotorSystem) -> Result<(), MachineError> {
        if self.sensors.is_empty() || self.sensors.len() > MAX_SENSORS {
            return Err(MachineError::new(
                "sensors",
                format!(
                    "{} sensors; a machine has 1 to {MAX_SENSORS}",
                    self.sensors.len()
                ),
            ));
        }
        for (i, sensor) in self.sensors.iter().enumerate() {
            let field = |name: &str| format!("sensors[{i}].{name}");
            check_name(&field("name"), &sensor.name)?;
            if self.sensors[..i].iter().any(|s| s.name == sensor.name) {
                return Err(MachineError::new(
                    field("name"),
                    format!("{:?} names two sensors", sensor.name),
                ));
            }
            sensor
                .metres_per_unit()
                .map_err(|reason| MachineError::new(field("units"), reason))?;
            if let Some(rate) = sensor.sample_rate_hz
                && !(rate.is_finite() && rate > 0.0)
            {
                return Err(MachineError::new(
                    field("sample_rate_hz"),
                    format!("must be a positive number of Hz, got {rate}"),
                ));
            }
            // The model-based verdict's own checks: two rotors, a rub limiter, the node.
            let probe = crate::assessment::ModelDiagnosis {
                samples: Vec::new(),
                sample_rate_hz: 1.0,
                sensor: sensor.channel(),
                n1_rpm: None,
                n2_rpm: None,
                speed_window: crate::diagnosis::DEFAULT_SPEED_WINDOW,
                max_order: crate::diagnosis::DEFAULT_MAX_ORDER,
                references: Vec::new(),
                other_channels: Vec::new(),
            };
            if let Err(error) = probe.check(system) {
                let at = error.field().unwrap_or_else(|| "system".to_owned());
                let text = error.to_string();
                let reason = text.strip_prefix(&format!("{at}: ")).unwrap_or(&text);
                let at = if at == "node" { field("node") } else { at };
                return Err(MachineError::new(at, reason));
            }
        }
        Ok(())
    }

    /// The sensor named `name` (as normalised: `" 7y"` finds `7y`).
    pub fn sensor(&self, name: &str) -> Option<&Sensor> {
        let name = normalised_name(name);
        self.sensors.iter().find(|s| s.name == name)
    }

    /// Its names normalised ([`normalised_name`]): the machine's, its sensors', its tags' keys
    /// and values. Two tag keys that normalise to one (`"site"` and `" site"`, or NFC and NFD
    /// spellings) are refused naming `tags` and both keys as given, rather than one dropped.
    pub fn normalise(&mut self) -> Result<(), MachineError> {
        self.name = normalised_name(&self.name);
        for sensor in &mut self.sensors {
            sensor.name = normalised_name(&sensor.name);
        }
        let mut tags = BTreeMap::new();
        let mut given: BTreeMap<String, String> = BTreeMap::new();
        for (key, value) in std::mem::take(&mut self.tags) {
            let normal = normalised_name(&key);
            if let Some(first) = given.get(&normal) {
                return Err(MachineError::new(
                    "tags",
                    format!(
                        "the keys {first:?} and {key:?} are one key, {normal:?}, once trimmed and in NFC; give one of them"
                    ),
                ));
            }
            given.insert(normal.clone(), key);
            tags.insert(normal, normalised_name(&value));
        }
        self.tags = tags;
        Ok(())
    }
}

/// `name` as the service keeps it: without surrounding white space, in Unicode NFC, so that
/// names that look the same and differ only in spelling (NFC against NFD) are one name.
pub fn normalised_name(name: &str) -> String {
    name.trim().nfc().collect()
}

/// The format characters (Unicode general category Cf): invisible, they make names that look
/// the same differ (a zero-width space, a BOM) or read in another order (bidi overrides).
const FORMAT_CHARACTERS: [(u32, u32); 21] = [
    (0x00AD, 0x00AD),
    (0x0600, 0x0605),
    (0x061C, 0x061C),
    (0x06DD, 0x06DD),
    (0x070F, 0x070F),
    (0x0890, 0x0891),
    (0x08E2, 0x08E2),
    (0x180E, 0x180E),
    (0x200B, 0x200F),
    (0x202A, 0x202E),
    (0x2060, 0x2064),
    (0x2066, 0x206F),
    (0xFEFF, 0xFEFF),
    (0xFFF9, 0xFFFB),
    (0x110BD, 0x110BD),
    (0x110CD, 0x110CD),
    (0x13430, 0x1343F),
    (0x1BCA0, 0x1BCA3),
    (0x1D173, 0x1D17A),
    (0xE0001, 0xE0001),
    (0xE0020, 0xE007F),
];

/// The schemas of names and tags as [`MachineSpec::check`] takes them, for the document:
/// what the service refuses, stated (1 to [`MAX_NAME_LENGTH`] characters, not blank, no
/// control or format character; at most [`MAX_TAGS`] tags).
pub mod schema {
    use utoipa::openapi::schema::{Object, ObjectBuilder, SchemaType, Type};

    use super::{FORMAT_CHARACTERS, MAX_NAME_LENGTH, MAX_TAGS};

    /// A regular-expression class of the characters a name may hold: none of the control
    /// (Cc) or format (Cf) characters. Astral ones are written as themselves.
    fn allowed() -> String {
        let mut class = String::from("^\\x00-\\x1f\\x7f-\\x9f");
        for (first, last) in FORMAT_CHARACTERS {
            for code in [first, last] {
                match char::from_u32(code) {
                    Some(c) if code > 0xFFFF => class.push(c),
                    _ => class += &format!("\\u{code:04x}"),
                }
                if first == last {
                    break;
                }
                if code == first {
                    class.push('-');
                }
            }
        }
        class
    }

    /// Text that may be empty, without control or format characters (a tag's value).
    fn text(nullable: bool, min_length: usize, pattern: String) -> ObjectBuilder {
        let kind = if nullable {
            SchemaType::from_iter([Type::String, Type::Null])
        } else {
            SchemaType::Type(Type::String)
        };
        ObjectBuilder::new()
            .schema_type(kind)
            .min_length((min_length > 0).then_some(min_length))
            .max_length(Some(MAX_NAME_LENGTH))
            .pattern(Some(pattern))
    }

    /// A name: 1 to 100 characters, at least one not white space, none a control or format
    /// character (it is trimmed and put in NFC before it is checked).
    fn name_builder(nullable: bool) -> ObjectBuilder {
        let class = allowed();
        text(nullable, 1, format!("^[{class}]*[{class}\\s][{class}]*$"))
    }

    /// A machine's name.
    pub fn machine_name() -> Object {
        name_builder(false).description(Some(MACHINE_NAME)).build()
    }

    /// A sensor's name.
    pub fn sensor_name() -> Object {
        name_builder(false)
            .description(Some(
                "Its name on the machine, unique there (`7y`, `lp-fan-vertical`).",
            ))
            .build()
    }

    /// A machine's name in a patch: absent or null leaves it as it is.
    pub fn patch_name() -> Object {
        name_builder(true).description(Some(MACHINE_NAME)).build()
    }

    const MACHINE_NAME: &str =
        "A human name, unique among the machines (`rig-3`, `engine 1207 test cell B`).";

    fn tags_builder(nullable: bool) -> ObjectBuilder {
        let kind = if nullable {
            SchemaType::from_iter([Type::Object, Type::Null])
        } else {
            SchemaType::Type(Type::Object)
        };
        let value = text(false, 0, format!("^[{}]*$", allowed())).build();
        ObjectBuilder::new()
            .schema_type(kind)
            .description(Some(
                "Free-form tags: site, fleet, serial number. Keys are names (1 to 100 characters, not blank, no control or format character; trimmed and put in NFC, and two keys that are then one key are refused naming `tags`), values at most 100 characters of the same kind; at most 32 tags.",
            ))
            .additional_properties(Some(utoipa::openapi::schema::Schema::Object(value)))
            .property_names(Some(name_builder(false).build()))
            .max_properties(Some(MAX_TAGS))
    }

    /// A machine's tags.
    pub fn tags() -> Object {
        tags_builder(false).build()
    }

    /// Tags in a patch: absent or null leaves them as they are.
    pub fn patch_tags() -> Object {
        tags_builder(true).build()
    }
}

/// Whether `c` is a control (Cc) or format (Cf) character.
fn is_control_or_format(c: char) -> bool {
    let code = u32::from(c);
    c.is_control()
        || FORMAT_CHARACTERS
            .iter()
            .any(|&(first, last)| (first..=last).contains(&code))
}

/// Refuses text holding a control or format character, naming its code point.
fn check_characters(field: &str, text: &str) -> Result<(), MachineError> {
    match text.chars().position(is_control_or_format) {
        None => Ok(()),
        Some(at) => {
            let c = text.chars().nth(at).unwrap_or_default();
            Err(MachineError::new(
                field,
                format!(
                    "holds U+{:04X} at character {at}, a control or format character; names take neither",
                    u32::from(c)
                ),
            ))
        }
    }
}

fn check_name(field: &str, name: &str) -> Result<(), MachineError> {
    check_characters(field, name)?;
    let length = name.chars().count();
    if name.trim().is_empty() || length > MAX_NAME_LENGTH {
        return Err(MachineError::new(
            field,
            format!("must be 1 to {MAX_NAME_LENGTH} printable characters, not blank, got {length}"),
        ));
    }
    Ok(())
}

/// A machine as the store keeps it. Times are seconds since the Unix epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    pub id: String,
    pub spec: MachineSpec,
    pub created_at: f64,
    pub updated_at: f64,
    /// 1 when created, one more on each change: a write names the version it read and is
    /// refused when the machine has moved on ([`MachineStore::update_machine`]).
    pub version: u64,
}

/// Seconds since the Unix epoch as RFC 3339 in UTC, to the millisecond.
pub fn rfc3339(seconds: f64) -> String {
    let nanos = (seconds * 1e9).round() as i128;
    let nanos = nanos - nanos % 1_000_000;
    time::OffsetDateTime::from_unix_timestamp_nanos(nanos)
        .ok()
        .and_then(|t| {
            t.format(&time::format_description::well_known::Rfc3339)
                .ok()
        })
        .unwrap_or_else(|| "1970-01-01T00:00:00Z".to_owned())
}

/// An RFC 3339 time (`2026-12-16T13:04:00Z`, any offset) as seconds since the Unix epoch.
pub fn parse_rfc3339(text: &str) -> Result<f64, String> {
    let time =
        time::OffsetDateTime::parse(text.trim(), &time::format_description::well_known::Rfc3339)
            .map_err(|e| format!("{text:?} is not an RFC 3339 time (2026-12-16T13:04:00Z): {e}"))?;
    Ok(time.unix_timestamp_nanos() as f64 / 1e9)
}
