//! Why a rotor system, its uncertainty or its speeds were refused, naming the field.

/// Why a rotor system or its speeds were rejected. `field` is the JSON path of the offending
/// value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    #[error("{field}: must be a finite number, got {value}")]
    NotFinite { field: String, value: f64 },
    #[error("{field}: must be positive, got {value}")]
    NotPositive { field: String, value: f64 },
    #[error("{field}: must not be negative, got {value}")]
    Negative { field: String, value: f64 },
    #[error("{field}: must lie between {min} and {max}, got {value}")]
    OutOfRange {
        field: String,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("{field}: there is no {kind} with id {id}")]
    UnknownId {
        field: String,
        kind: &'static str,
        id: String,
    },
    #[error("{field}: {kind} id {id} is used twice")]
    DuplicateId {
        field: String,
        kind: &'static str,
        id: String,
    },
    #[error("{field}: at least one {kind} is needed")]
    Empty { field: String, kind: &'static str },
    #[error("{field}: joins rotor {first} to rotor {second}; a shaft segment stays on one rotor")]
    SegmentJoinsRotors {
        field: String,
        first: String,
        second: String,
    },
    #[error("{field}: joins node {node} to itself")]
    SegmentJoinsNodeToItself { field: String, node: u32 },
    #[error(
        "{field}: both races sit on the same rotor, {rotor}; a bearing joins a rotor to another rotor, a pedestal or ground"
    )]
    RacesOnSameRotor { field: String, rotor: String },
    #[error("{field}: a ball bearing needs at least one ball, got 0")]
    ZeroBalls { field: String },
    #[error("speeds_rpm.{rotor}: no speed given for rotor {rotor}")]
    MissingSpeed { rotor: String },
    #[error("speeds_rpm.{rotor}: there is no rotor with id {rotor}")]
    UnknownRotorSpeed { rotor: String },
}

impl ModelError {
    /// The JSON path of the value that was rejected.
    pub fn field(&self) -> String {
        match self {
            Self::NotFinite { field, .. }
            | Self::NotPositive { field, .. }
            | Self::Negative { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::UnknownId { field, .. }
            | Self::DuplicateId { field, .. }
            | Self::Empty { field, .. }
            | Self::SegmentJoinsRotors { field, .. }
            | Self::SegmentJoinsNodeToItself { field, .. }
            | Self::RacesOnSameRotor { field, .. }
            | Self::ZeroBalls { field } => field.clone(),
            Self::MissingSpeed { rotor } | Self::UnknownRotorSpeed { rotor } => {
                format!("speeds_rpm.{rotor}")
            }
        }
    }
}
