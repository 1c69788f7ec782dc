//! Why a rotor system, its uncertainty or its speeds were refused, naming the field.

/// Why a rotor system or its speeds were rejected. `field` is the JSON path of the offending
/// value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A number that is NaN or infinite.
    #[error("{field}: must be a finite number, got {value}")]
    NotFinite {
        /// The value's JSON path.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A number that must be above zero.
    #[error("{field}: must be positive, got {value}")]
    NotPositive {
        /// The value's JSON path.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A number that must be zero or above.
    #[error("{field}: must not be negative, got {value}")]
    Negative {
        /// The value's JSON path.
        field: String,
        /// The value given.
        value: f64,
    },
    /// A number outside its range, both ends included.
    #[error("{field}: must lie between {min} and {max}, got {value}")]
    OutOfRange {
        /// The value's JSON path.
        field: String,
        /// The value given.
        value: f64,
        /// The range's low end.
        min: f64,
        /// The range's high end.
        max: f64,
    },
    /// A reference to an element that does not exist.
    #[error("{field}: there is no {kind} with id {id}")]
    UnknownId {
        /// The reference's JSON path.
        field: String,
        /// What it refers to (`node`, `rotor`, `pedestal`).
        kind: &'static str,
        /// The id given.
        id: String,
    },
    /// Two elements of one kind with the same id.
    #[error("{field}: {kind} id {id} is used twice")]
    DuplicateId {
        /// The second one's JSON path.
        field: String,
        /// What kind of element.
        kind: &'static str,
        /// The id used twice.
        id: String,
    },
    /// A list that needs at least one element.
    #[error("{field}: at least one {kind} is needed")]
    Empty {
        /// The list's JSON path.
        field: String,
        /// What it lists.
        kind: &'static str,
    },
    /// A shaft segment between nodes of two rotors.
    #[error("{field}: joins rotor {first} to rotor {second}; a shaft segment stays on one rotor")]
    SegmentJoinsRotors {
        /// The segment's JSON path.
        field: String,
        /// Its first node's rotor.
        first: String,
        /// Its second node's rotor.
        second: String,
    },
    /// A shaft segment from a node to itself.
    #[error("{field}: joins node {node} to itself")]
    SegmentJoinsNodeToItself {
        /// The segment's JSON path.
        field: String,
        /// The node.
        node: u32,
    },
    /// A bearing whose inner and outer races are on one rotor.
    #[error(
        "{field}: both races sit on the same rotor, {rotor}; a bearing joins a rotor to another rotor, a pedestal or ground"
    )]
    RacesOnSameRotor {
        /// The bearing's JSON path.
        field: String,
        /// The rotor both races sit on.
        rotor: String,
    },
    /// A ball bearing without balls.
    #[error("{field}: a ball bearing needs at least one ball, got 0")]
    ZeroBalls {
        /// The ball count's JSON path.
        field: String,
    },
    /// A rotor without a speed.
    #[error("speeds_rpm.{rotor}: no speed given for rotor {rotor}")]
    MissingSpeed {
        /// The rotor's id.
        rotor: String,
    },
    /// A speed for a rotor the system does not have.
    #[error("speeds_rpm.{rotor}: there is no rotor with id {rotor}")]
    UnknownRotorSpeed {
        /// The id given.
        rotor: String,
    },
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
