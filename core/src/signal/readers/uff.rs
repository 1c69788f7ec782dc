//! Universal file format, dataset 58 (function at nodal DOF), ASCII (`58`) and binary (`58b`).
//!
//! A dataset sits between lines `-1`; its second line names it (`58`, or `58b` followed by the
//! byte order, 1 little- or 2 big-endian, the floating-point format, the number of ASCII
//! lines and the number of binary bytes that follow). Eleven header records follow:
//! ID lines 1–5 (line 1 names the channel; line 3 carries the date), record 6 (function type,
//! the response node and direction), record 7 (the ordinate data type: 2 real single, 4 real
//! double, 5 and 6 complex; the number of points; the abscissa spacing, 1 even, 0 uneven; the
//! abscissa minimum and increment), records 8 to 11 (the axes; the ordinate's units label on
//! record 9). Then the data: ordinates, or abscissa–ordinate pairs when uneven; in ASCII one
//! value after another, in binary IEEE 754 values of 4 or 8 bytes.
//!
//! The sample rate is one over the abscissa increment (for uneven data, over the mean step of
//! the abscissae, which must be uniform within 1%). Datasets other than 58 are skipped.

use super::bytes::{ByteCursor, Numeric};
use super::recording::{RecordedChannel, Recording};
use super::{ReadError, ReadOptions};

/// Lines of a byte slice with the offset of each.
struct Lines<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Lines<'a> {
    fn next_line(&mut self) -> Option<(usize, &'a str)> {
        if self.at >= self.bytes.len() {
            return None;
        }
        let start = self.at;
        let end = self.bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(self.bytes.len(), |p| start + p);
        self.at = (end + 1).min(self.bytes.len());
        let line = std::str::from_utf8(&self.bytes[start..end]).unwrap_or("");
        Some((start, line.trim_end_matches('\r')))
    }
}

fn malformed(offset: usize, reason: impl Into<String>) -> ReadError {
    ReadError::Malformed {
        format: "UFF",
        offset,
        reason: reason.into(),
    }
}

/// Reads every dataset 58 of a UFF file.
pub(super) fn read(bytes: &[u8], options: &ReadOptions) -> Result<Recording, ReadError> {
    let mut lines = Lines { bytes, at: 0 };
    let mut recording = Recording::default();
    let mut marked = false;
    while let Some((at, line)) = lines.next_line() {
        // A dataset starts on the line after a `-1` (one dataset's `-1` may close another).
        if !marked || line.trim() == "-1" {
            marked = line.trim() == "-1";
            continue;
        }
        marked = false;
        let mut words = line.split_whitespace();
        match words.next() {
            Some("58") => {
                recording
                    .channels
                    .push(dataset(&mut lines, at, None, options)?);
                skip_dataset(&mut lines);
            }
            Some("58b") => {
                let binary = binary_header(&mut words, at)?;
                recording
                    .channels
                    .push(dataset(&mut lines, at, Some(binary), options)?);
                skip_dataset(&mut lines);
            }
            _ => skip_dataset(&mut lines),
        }
    }
    if recording.channels.is_empty() {
        return Err(malformed(
            0,
            "no dataset 58 (function at nodal DOF) in the file",
        ));
    }
    Ok(recording)
}

fn skip_dataset(lines: &mut Lines<'_>) {
    while let Some((_, line)) = lines.next_line() {
        if line.trim() == "-1" {
            return;
        }
    }
}

/// A binary dataset's byte order and length of data.
struct Binary {
    big_endian: bool,
    bytes: usize,
}

fn binary_header<'a>(
    words: &mut impl Iterator<Item = &'a str>,
    at: usize,
) -> Result<Binary, ReadError> {
    let fields: Vec<i64> = words.take(4).filter_map(|w| w.parse().ok()).collect();
    let [order, float, _, bytes] = fields[..] else {
        return Err(malformed(
            at,
            "58b: the header line needs the byte order, the float format, the ASCII lines and the bytes",
        ));
    };
    if float != 2 {
        return Err(malformed(
            at,
            format!("58b: floating-point format {float}, not 2 (IEEE 754)"),
        ));
    }
    Ok(Binary {
        big_endian: order == 2,
        bytes: usize::try_from(bytes).map_err(|_| malformed(at, format!("58b: {bytes} bytes")))?,
    })
}

/// What record 7 says of the data.
struct Layout {
    numeric: Numeric,
    points: usize,
    even: bool,
    increment: f64,
}

fn record_7(line: &str, at: usize, channel: &str) -> Result<Layout, ReadError> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let number = |k: usize, field: &str| -> Result<f64, ReadError> {
        words
            .get(k)
            .and_then(|w| w.replace(['D', 'd'], "e").parse().ok())
            .ok_or_else(|| malformed(at, format!("channel {channel:?}, record 7: no {field}")))
    };
    let data_type = number(0, "ordinate data type")? as i64;
    let numeric = match data_type {
        2 => Numeric::F32,
        4 => Numeric::F64,
        5 | 6 => {
            return Err(ReadError::BadChannel {
                format: "UFF",
                channel: channel.to_owned(),
                reason: format!(
                    "record 7: complex ordinates (data type {data_type}) are not a time signal"
                ),
            });
        }
        other => {
            return Err(malformed(
                at,
                format!(
                    "channel {channel:?}, record 7: ordinate data type {other}, not 2, 4, 5 or 6"
                ),
            ));
        }
    };
    Ok(Layout {
        numeric,
        points: number(1, "number of points")? as usize,
        even: number(2, "abscissa spacing")? == 1.0,
        increment: number(4, "abscissa increment")?,
    })
}

/// Reads one dataset 58 after its type line at `at`.
fn dataset(
    lines: &mut Lines<'_>,
    at: usize,
    binary: Option<Binary>,
    options: &ReadOptions,
) -> Result<RecordedChannel, ReadError> {
    let mut header = Vec::with_capacity(11);
    for k in 0..11 {
        let line = lines.next_line().ok_or_else(|| {
            malformed(
                lines.at,
                format!("dataset 58: header record {} missing (truncated)", k + 1),
            )
        })?;
        header.push(line);
    }
    let name = header[0].1.trim().to_owned();
    let layout = record_7(header[6].1, header[6].0, &name)?;
    if layout.points > options.max_samples {
        return Err(ReadError::TooLong {
            max: options.max_samples,
        });
    }
    let values = if layout.even {
        layout.points
    } else {
        2 * layout.points
    };
    let data = match binary {
        Some(b) => binary_values(lines, &layout, values, &b, &name)?,
        None => ascii_values(lines, values, &name)?,
    };
    let (samples, increment) = if layout.even {
        (data, layout.increment)
    } else {
        uneven(&data, at, &name)?
    };
    if !(increment.is_finite() && increment > 0.0) {
        return Err(ReadError::BadChannel {
            format: "UFF",
            channel: name,
            reason: format!("record 7: abscissa increment {increment}, not a positive time step"),
        });
    }
    let unit = header[8]
        .1
        .get(47..)
        .map(str::trim)
        .filter(|u| !u.is_empty() && *u != "NONE");
    let date = header[2].1.trim();
    Ok(RecordedChannel {
        sample_rate_hz: Some(1.0 / increment),
        unit: unit.map(str::to_owned),
        start_time: (!date.is_empty() && date != "NONE").then(|| date.to_owned()),
        ..RecordedChannel::new(name, samples)
    })
}

fn ascii_values(lines: &mut Lines<'_>, values: usize, name: &str) -> Result<Vec<f64>, ReadError> {
    // No more than the bytes left could hold (two a value at least): a header's count alone
    // does not allocate.
    let mut out = Vec::with_capacity(values.min((lines.bytes.len() - lines.at) / 2));
    while out.len() < values {
        let (at, line) = lines.next_line().ok_or_else(|| {
            malformed(
                lines.at,
                format!(
                    "channel {name:?}: {} of {values} values, then the end of the file (truncated)",
                    out.len()
                ),
            )
        })?;
        if line.trim() == "-1" {
            return Err(malformed(
                at,
                format!(
                    "channel {name:?}: {} of {values} values, then the dataset ends",
                    out.len()
                ),
            ));
        }
        for word in line.split_whitespace() {
            let value = word.replace(['D', 'd'], "e").parse().map_err(|_| {
                malformed(at, format!("channel {name:?}: {word:?} is not a number"))
            })?;
            out.push(value);
        }
    }
    out.truncate(values);
    Ok(out)
}

fn binary_values(
    lines: &mut Lines<'_>,
    layout: &Layout,
    values: usize,
    binary: &Binary,
    name: &str,
) -> Result<Vec<f64>, ReadError> {
    let size = layout.numeric.size();
    let needed = values * size;
    let mut cursor = ByteCursor::new(&lines.bytes[lines.at..], lines.at, "UFF");
    let data = cursor.take(
        binary.bytes.max(needed),
        &format!("channel {name:?}: binary data"),
    )?;
    lines.at += cursor.position();
    let mut out = Vec::with_capacity(values);
    layout
        .numeric
        .decode_into(&data[..needed], binary.big_endian, &mut out);
    Ok(out)
}

/// Abscissa–ordinate pairs: the ordinates and the abscissae's step, checked uniform.
fn uneven(pairs: &[f64], at: usize, name: &str) -> Result<(Vec<f64>, f64), ReadError> {
    let x: Vec<f64> = pairs.iter().step_by(2).copied().collect();
    let y: Vec<f64> = pairs.iter().skip(1).step_by(2).copied().collect();
    if x.len() < 2 {
        return Err(malformed(
            at,
            format!("channel {name:?}: fewer than two points"),
        ));
    }
    let step = (x[x.len() - 1] - x[0]) / (x.len() - 1) as f64;
    if let Some(k) = x
        .windows(2)
        .position(|w| ((w[1] - w[0]) - step).abs() > 0.01 * step.abs())
    {
        return Err(ReadError::BadChannel {
            format: "UFF",
            channel: name.to_owned(),
            reason: format!(
                "abscissa {} steps by {} s where the mean step is {step} s; the samples must be uniform",
                k + 1,
                x[k + 1] - x[k]
            ),
        });
    }
    Ok((y, step))
}
