//! Uploads (`multipart/form-data`): their parts read as they arrive, each checked against the
//! parts the route takes, and a part read as a signal or a number.

use axum::extract::Multipart;

use super::error::{ApiError, Code};
use crate::signal::readers::{Format, ReadOptions, Signal, read_signal};

/// One part of an upload: its name, its file name, its bytes.
pub(super) struct UploadPart {
    pub name: String,
    pub file_name: Option<String>,
    pub bytes: axum::body::Bytes,
}

impl UploadPart {
    /// The part read as a signal in the format its file name (or its bytes) says; an error's
    /// field is put under `prefix`, `fallback` where the reader names none.
    pub(super) fn signal(
        &self,
        read: &ReadOptions,
        prefix: &str,
        fallback: &str,
    ) -> Result<Signal, ApiError> {
        let format = self
            .file_name
            .as_deref()
            .and_then(Format::from_name)
            .unwrap_or_else(|| Format::sniff(&self.bytes));
        read_signal(&self.bytes, format, read).map_err(|e| {
            let api = ApiError::from(e);
            let field = api.field.clone().unwrap_or_else(|| fallback.to_owned());
            api.with_field(format!("{prefix}{field}"))
        })
    }
}

impl UploadPart {
    /// The file's LP and HP tach channels, named `lp` and `hp`, read as `read` reads the
    /// signal; an error's field is under `tach.lp.` or `tach.hp.`.
    pub(super) fn tach_channels(
        &self,
        read: &ReadOptions,
        lp: &str,
        hp: &str,
    ) -> Result<(Signal, Signal), ApiError> {
        let channel = |name: &str, field: &str| {
            let at = ReadOptions {
                channel: Some(name.to_owned()),
                ..read.clone()
            };
            self.signal(&at, field, "channel")
        };
        Ok((channel(lp, "tach.lp.")?, channel(hp, "tach.hp.")?))
    }
}

/// In a route's `allowed` parts: any part named as a sensor (`7x`, `5y`) is taken, each a
/// further channel of the record.
pub(super) const SENSOR_PARTS: &str = "{sensor}";

/// The sensor an upload's part is named as, `7x` (a node id, then x or y), if it is one.
pub(super) fn sensor_part(name: &str) -> Option<crate::simulation::Channel> {
    name.parse().ok()
}

/// The parts of an upload as they arrive: each one of `allowed` (named as a sensor where it
/// holds [`SENSOR_PARTS`]), each at most once unless `repeatable`.
pub(super) async fn read_parts(
    mut multipart: Multipart,
    allowed: &[&str],
    repeatable: &[&str],
) -> Result<Vec<UploadPart>, ApiError> {
    let malformed = super::extract::multipart_error;
    let mut parts: Vec<UploadPart> = Vec::new();
    while let Some(field) = multipart.next_field().await.map_err(malformed)? {
        let name = field.name().unwrap_or_default().to_owned();
        if parts.iter().any(|p| p.name == name) && !repeatable.contains(&name.as_str()) {
            return Err(ApiError::new(
                Code::DuplicatePart,
                format!("{name:?}: given twice; each part of an upload is taken once"),
            )
            .with_field(name));
        }
        let sensor = allowed.contains(&SENSOR_PARTS) && sensor_part(&name).is_some();
        if !allowed.contains(&name.as_str()) && !sensor {
            return Err(ApiError::new(
                Code::UnknownPart,
                format!(
                    "{name:?}: not a part this upload takes ({})",
                    allowed.join(", ")
                ),
            )
            .with_field(name));
        }
        let file_name = field.file_name().map(str::to_owned);
        let bytes = field.bytes().await.map_err(malformed)?;
        parts.push(UploadPart {
            name,
            file_name,
            bytes,
        });
    }
    Ok(parts)
}

/// A form field as a number.
pub(super) fn number<T: std::str::FromStr>(name: &str, text: &str) -> Result<T, ApiError> {
    text.trim().parse().map_err(|_| {
        ApiError::unprocessable(format!("{name}: {text:?} is not a number")).with_field(name)
    })
}
