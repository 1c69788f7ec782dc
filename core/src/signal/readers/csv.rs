//! Delimited text: one column of samples, or a time column and value columns.
//!
//! - The delimiter is found on the first row: a tab, else a semicolon, else a comma, else runs
//!   of spaces. Cells are trimmed and may be double-quoted. With a semicolon or tab
//!   delimiter a decimal comma (`0,25`) is read as a decimal point (with spaces, a comma
//!   would be taken for the delimiter).
//! - Blank lines and lines starting with `#` are skipped.
//! - The first row is a header when any of its cells is not a number.
//! - With two or more columns, the first is time, in seconds, when its values say so, whatever
//!   its header (`time`, `Zeit`, `seconds`, `x` or none): when they never fall and end above
//!   where they start. Its steps must then be uniform, each within
//!   [`TIME_STEP_TOLERANCE`] (1%) of the mean step, and the sample rate is one over the mean
//!   step; a rising column with an uneven step is refused, naming the column and the row.
//!   A first column that counts samples (integers rising by exactly 1) is a sample index: it
//!   is not read as a signal, and the rate must be given. A first column headed as time
//!   ([`names_time`]: `t`, `time…`, `zeit…`, `sec…`, `s`) that falls somewhere is refused,
//!   naming the row; any other first column is a value column.
//! - A file with several value columns is read at the one asked for (by header or by index):
//!   without one it is refused with the list of its columns, never guessed.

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

    let first = match columns {
        1 => FirstColumn::Values,
        _ => first_column(
            header.as_ref().map(|h| h[0].as_str()),
            &column(0).collect::<Vec<_>>(),
            &row_numbers,
        )?,
    };
    let first_value = usize::from(first != FirstColumn::Values);
    let value_names: Vec<String> = (first_value..columns)
        .map(|c| {
            header
                .as_ref()
                .map_or_else(|| (c - first_value).to_string(), |h| h[c].clone())
        })
        .collect();

    let rate = match first {
        FirstColumn::Time { sample_rate_hz } => Some(sample_rate_hz),
        FirstColumn::SampleIndex | FirstColumn::Values => None,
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

/// Reads the chosen column, named by its header (or its index), at the time column's rate
/// when there is one.
pub(super) fn read(bytes: &[u8], options: &ReadOptions) -> Result<RecordedChannel, ReadError> {
    let mut table = read_table(bytes, options)?;
    let chosen = match options.channel.as_deref() {
        None if table.names.len() > 1 => {
            return Err(ReadError::ChannelNeeded {
                available: table.names,
            });
        }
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
    Ok(RecordedChannel {
        sample_rate_hz: table.sample_rate_hz,
        ..RecordedChannel::new(table.names.swap_remove(chosen), samples)
    })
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

/// The most a time column's step may differ from its mean step, as a fraction of the mean.
const TIME_STEP_TOLERANCE: f64 = 0.01;

/// What a file's first column holds.
#[derive(Debug, Clone, Copy, PartialEq)]
enum FirstColumn {
    /// Time, s, at this rate.
    Time { sample_rate_hz: f64 },
    /// Sample numbers (0, 1, 2, …): no rate of their own.
    SampleIndex,
    /// A signal like the others.
    Values,
}

/// Whether a header names time: `t`, `s`, or one starting `time`, `zeit`, `sec` or `t_`,
/// `t [`, `t(` (a unit after it), in any case.
fn names_time(header: &str) -> bool {
    let header = header.trim().to_lowercase();
    ["time", "zeit", "sec", "t_", "t [", "t[", "t (", "t("]
        .iter()
        .any(|p| header.starts_with(p))
        || header == "t"
        || header == "s"
}

/// The first column read by its values (see the module's doc); `header` is its header cell.
fn first_column(
    header: Option<&str>,
    values: &[f64],
    rows: &[usize],
) -> Result<FirstColumn, ReadError> {
    let name = header.map_or_else(|| "1".to_owned(), str::to_owned);
    let falls = values.windows(2).position(|pair| pair[1] < pair[0]);
    let rises = values.len() >= 2 && values[values.len() - 1] > values[0];
    match falls {
        None if rises => {}
        Some(k) if header.is_some_and(names_time) => {
            return Err(ReadError::TimeNotRising {
                column: name,
                row: rows[k + 1],
                from: values[k],
                to: values[k + 1],
            });
        }
        _ => return Ok(FirstColumn::Values),
    }
    let counts_samples = values.windows(2).all(|pair| pair[1] - pair[0] == 1.0)
        && values.iter().all(|v| v.fract() == 0.0);
    if counts_samples && !header.is_some_and(names_time) {
        return Ok(FirstColumn::SampleIndex);
    }
    let mean_step = (values[values.len() - 1] - values[0]) / (values.len() - 1) as f64;
    for (k, pair) in values.windows(2).enumerate() {
        let step = pair[1] - pair[0];
        if (step - mean_step).abs() > TIME_STEP_TOLERANCE * mean_step {
            return Err(ReadError::NonUniformTime {
                column: name,
                row: rows[k + 1],
                step,
                mean_step,
            });
        }
    }
    Ok(FirstColumn::Time {
        sample_rate_hz: 1.0 / mean_step,
    })
}
