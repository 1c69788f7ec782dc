//! Delimited text: one column of samples, or a time column and value columns.
//!
//! - The delimiter is found on the first row: a tab, else a semicolon, else a comma, else runs
//!   of spaces. Cells are trimmed and may be double-quoted. With a semicolon or tab
//!   delimiter a decimal comma (`0,25`) is read as a decimal point (with spaces, a comma
//!   would be taken for the delimiter).
//! - Blank lines and lines starting with `#` are skipped.
//! - The first row is a header when any of its cells is not a number.
//! - The first column is time, in seconds, when its header starts with `t` (`t`, `time`,
//!   `time_s`), or, with no header and two or more columns, when it rises strictly over the
//!   whole file. Its steps must then be uniform (each within 1% of the mean step), and the
//!   sample rate is one over the mean step.

use super::recording::{RecordedChannel, Recording};
use super::{ReadError, ReadOptions, channel_index};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Delimiter {
    Tab,
    Semicolon,
    Comma,
    Spaces,
}

impl Delimiter {
    fn detect(line: &str) -> Self {
        if line.contains('\t') {
            Self::Tab
        } else if line.contains(';') {
            Self::Semicolon
        } else if line.contains(',') {
            Self::Comma
        } else {
            Self::Spaces
        }
    }

    fn split(self, line: &str) -> Box<dyn Iterator<Item = &str> + '_> {
        fn unquote(cell: &str) -> &str {
            let cell = cell.trim();
            cell.strip_prefix('"')
                .and_then(|c| c.strip_suffix('"'))
                .unwrap_or(cell)
        }
        match self {
            Self::Tab => Box::new(line.split('\t').map(unquote)),
            Self::Semicolon => Box::new(line.split(';').map(unquote)),
            Self::Comma => Box::new(line.split(',').map(unquote)),
            Self::Spaces => Box::new(line.split_whitespace().map(unquote)),
        }
    }

    fn parse(self, cell: &str) -> Option<f64> {
        cell.parse().ok().or_else(|| {
            (self != Self::Comma && cell.contains(','))
                .then(|| cell.replace(',', ".").parse().ok())
                .flatten()
        })
    }
}

/// The value columns of a file, by name, and the time column's rate.
struct Table {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    sample_rate_hz: Option<f64>,
}

/// Reads every column of a file.
fn read_table(bytes: &[u8], options: &ReadOptions) -> Result<Table, ReadError> {
    let text = std::str::from_utf8(bytes).map_err(|e| ReadError::NotText {
        reason: e.to_string(),
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, line)| (i + 1, line.trim()))
        .filter(|(_, line)| !line.is_empty() && !line.starts_with('#'));
    let Some((first_row, first)) = rows.next() else {
        return Err(ReadError::Empty);
    };
    let delimiter = Delimiter::detect(first);
    let first_cells: Vec<&str> = delimiter.split(first).collect();
    let columns = first_cells.len();
    let header: Option<Vec<String>> = first_cells
        .iter()
        .any(|c| delimiter.parse(c).is_none())
        .then(|| first_cells.iter().map(|c| (*c).to_owned()).collect());

    // Parse every row into numbers first: the time column is decided on the whole file.
    let mut table: Vec<f64> = Vec::new();
    let mut row_numbers: Vec<usize> = Vec::new();
    let data_rows = header
        .is_none()
        .then_some((first_row, first))
        .into_iter()
        .chain(rows);
    for (row, line) in data_rows {
        if row_numbers.len() >= options.max_samples {
            return Err(ReadError::TooLong {
                max: options.max_samples,
            });
        }
        let mut found = 0;
        for (c, cell) in delimiter.split(line).enumerate() {
            found += 1;
            if c >= columns {
                continue;
            }
            let value = delimiter.parse(cell).ok_or_else(|| ReadError::NonNumeric {
                row,
                column: c + 1,
                text: cell.chars().take(40).collect(),
            })?;
            if !value.is_finite() {
                return Err(ReadError::NotFiniteCell {
                    row,
                    column: c + 1,
                    value,
                });
            }
            table.push(value);
        }
        if found != columns {
            return Err(ReadError::RaggedRow {
                row,
                expected: columns,
                found,
            });
        }
        row_numbers.push(row);
    }
    if row_numbers.is_empty() {
        return Err(ReadError::Empty);
    }
    let column = |c: usize| table.iter().skip(c).step_by(columns).copied();

    let has_time = columns >= 2
        && match &header {
            Some(names) => names[0].to_ascii_lowercase().starts_with('t'),
            None => column(0).zip(column(0).skip(1)).all(|(a, b)| b > a),
        };
    let first_value = usize::from(has_time);
    let value_names: Vec<String> = (first_value..columns)
        .map(|c| {
            header
                .as_ref()
                .map_or_else(|| (c - first_value).to_string(), |h| h[c].clone())
        })
        .collect();

    let rate = if has_time {
        Some(time_column_rate(
            &column(0).collect::<Vec<_>>(),
            &row_numbers,
        )?)
    } else {
        None
    };
    let columns_read = (first_value..columns)
        .map(|c| column(c).collect())
        .collect();
    Ok(Table {
        names: value_names,
        columns: columns_read,
        sample_rate_hz: rate,
    })
}

/// Reads the chosen column; returns samples, the time column's sample rate, the channel name.
pub(super) fn read(
    bytes: &[u8],
    options: &ReadOptions,
) -> Result<(Vec<f64>, Option<f64>, String), ReadError> {
    let mut table = read_table(bytes, options)?;
    let chosen = match options.channel.as_deref() {
        None => 0,
        Some(name) => match table.names.iter().position(|n| n == name) {
            Some(k) => k,
            None => match channel_index(Some(name)) {
                Some(k) if k < table.names.len() => k,
                Some(index) => {
                    return Err(ReadError::ChannelOutOfRange {
                        index,
                        channels: table.names.len(),
                    });
                }
                None => {
                    return Err(ReadError::UnknownChannel {
                        name: name.to_owned(),
                        available: table.names,
                    });
                }
            },
        },
    };
    let samples = std::mem::take(&mut table.columns[chosen]);
    Ok((
        samples,
        table.sample_rate_hz,
        table.names.swap_remove(chosen),
    ))
}

/// Every value column as a channel named by its header (or its index), at the time column's
/// rate when there is one.
pub(super) fn read_recording(bytes: &[u8], options: &ReadOptions) -> Result<Recording, ReadError> {
    let table = read_table(bytes, options)?;
    let channels = table
        .names
        .into_iter()
        .zip(table.columns)
        .map(|(name, samples)| RecordedChannel {
            sample_rate_hz: table.sample_rate_hz,
            ..RecordedChannel::new(name, samples)
        })
        .collect();
    Ok(Recording { channels })
}

/// One over the mean step of a time column, after checking that every step is within 1% of
/// the mean.
fn time_column_rate(times: &[f64], rows: &[usize]) -> Result<f64, ReadError> {
    if times.len() < 2 {
        return Err(ReadError::MissingSampleRate);
    }
    let mean_step = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
    for (k, pair) in times.windows(2).enumerate() {
        let step = pair[1] - pair[0];
        if mean_step <= 0.0 || (step - mean_step).abs() > 0.01 * mean_step {
            return Err(ReadError::NonUniformTime {
                row: rows[k + 1],
                step,
                mean_step,
            });
        }
    }
    Ok(1.0 / mean_step)
}
