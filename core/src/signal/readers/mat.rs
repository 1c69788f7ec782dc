//! MATLAB level 5 MAT-files (what `scipy.io.savemat` and MATLAB's `save -v7` write): a
//! 128-byte header (text starting `MATLAB 5.0 MAT-file`, a version, `IM` or `MI` for the byte
//! order), then data elements, each a matrix (`miMATRIX`) or a zlib-compressed matrix
//! (`miCOMPRESSED`).
//!
//! Channels: every real numeric vector (1×N or N×1) is a channel named by its variable; the
//! columns of an N×C matrix are channels `name[0]`, `name[1]`, …; the fields of a 1×1 struct
//! are channels in the struct's group. The sample rate is a scalar named `fs`, `Fs`,
//! `sample_rate`, `sample_rate_hz`, `sampling_rate` or `rate` (or its inverse, `dt`), beside
//! the channels (in the struct, or at the top for every channel). A char variable or field
//! `unit` (or `units`) gives the unit. Cells, sparse matrices, objects and complex matrices
//! are not channels.

use std::io::Read;

use super::bytes::{ByteCursor, Numeric};
use super::recording::{RecordedChannel, Recording};
use super::{ReadError, ReadOptions};

const HEADER: usize = 128;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;
const RATE_NAMES: [&str; 5] = [
    "fs",
    "sample_rate",
    "sample_rate_hz",
    "sampling_rate",
    "rate",
];

/// A variable's value, as far as channels need it.
#[derive(Debug)]
enum Value {
    /// A real numeric array: dimensions and column-major values.
    Numeric {
        dims: Vec<usize>,
        values: Vec<f64>,
    },
    Text(String),
    /// A 1×1 struct's fields.
    Struct(Vec<Variable>),
    /// Not a channel (cell, sparse, object, complex, an array of structs).
    Other,
}

#[derive(Debug)]
struct Variable {
    name: String,
    value: Value,
}

/// Reads every channel of a MAT-file.
pub(super) fn read(bytes: &[u8], options: &ReadOptions) -> Result<Recording, ReadError> {
    let mut header = ByteCursor::new(bytes, 0, "MAT");
    let text = header.take(HEADER, "header")?;
    if !text.starts_with(b"MATLAB 5.0 MAT-file") {
        return Err(header.error_at(
            0,
            "header: not \"MATLAB 5.0 MAT-file\" (not a MAT v5 file; v7.3 files are HDF5)",
        ));
    }
    let big_endian = match &text[126..128] {
        b"IM" => false,
        b"MI" => true,
        other => {
            return Err(header.error_at(
                126,
                format!("header: byte order mark {other:?}, not \"IM\" or \"MI\""),
            ));
        }
    };
    let mut cursor = ByteCursor::new(&bytes[HEADER..], HEADER, "MAT");
    cursor.big_endian = big_endian;
    let mut variables = Vec::new();
    while cursor.remaining() > 0 {
        if let Some(v) = top_element(&mut cursor, options)? {
            variables.push(v);
        }
    }
    Ok(channels(variables))
}

/// A data element's tag: its type, its length and whether it was the small format (data in
/// the tag's second four bytes).
fn tag(cursor: &mut ByteCursor<'_>) -> Result<(u32, usize, bool), ReadError> {
    let first = cursor.u32("data element tag")?;
    if first >> 16 != 0 {
        // Small data element: the length in the upper half, the type in the lower.
        return Ok((first & 0xFFFF, (first >> 16) as usize, true));
    }
    let length = cursor.u32("data element length")? as usize;
    Ok((first, length, false))
}

/// The body of an element and the padding to its 8-byte boundary.
fn body<'a>(
    cursor: &mut ByteCursor<'a>,
    length: usize,
    small: bool,
    what: &str,
) -> Result<&'a [u8], ReadError> {
    let room = if small { 4 } else { length.div_ceil(8) * 8 };
    if small && length > 4 {
        return Err(cursor.error(format!(
            "{what}: a small element of {length} bytes (at most 4)"
        )));
    }
    let padded = cursor.take(room.min(cursor.remaining()).max(length), what)?;
    Ok(&padded[..length])
}

/// A top-level element: a matrix, or a compressed one inflated first.
fn top_element(
    cursor: &mut ByteCursor<'_>,
    options: &ReadOptions,
) -> Result<Option<Variable>, ReadError> {
    let at = cursor.offset();
    let (kind, length, small) = tag(cursor)?;
    match kind {
        MI_COMPRESSED => {
            let compressed = cursor.take(length, "compressed element")?;
            let mut inflated = Vec::new();
            flate2::read::ZlibDecoder::new(compressed)
                .take((options.max_samples as u64 + 1) * 8 + 4096)
                .read_to_end(&mut inflated)
                .map_err(|e| cursor.error_at(at, format!("compressed element: {e}")))?;
            let mut inner = ByteCursor::new(&inflated, at, "MAT");
            inner.big_endian = cursor.big_endian;
            let (kind, length, small) = tag(&mut inner)?;
            if kind != MI_MATRIX {
                return Err(inner.error_at(
                    at,
                    format!("compressed element of type {kind}, not a matrix (14)"),
                ));
            }
            let data = body(&mut inner, length, small, "matrix")?;
            matrix(data, at, cursor.big_endian).map(Some)
        }
        MI_MATRIX => {
            let data = body(cursor, length, small, "matrix")?;
            matrix(data, at + 8, cursor.big_endian).map(Some)
        }
        _ => {
            body(cursor, length, small, "data element")?;
            Ok(None)
        }
    }
}

/// The numeric type of a data element type (miINT8 … miUINT64).
fn numeric(kind: u32) -> Option<Numeric> {
    Some(match kind {
        1 => Numeric::I8,
        2 => Numeric::U8,
        3 => Numeric::I16,
        4 => Numeric::U16,
        5 => Numeric::I32,
        6 => Numeric::U32,
        7 => Numeric::F32,
        9 => Numeric::F64,
        12 => Numeric::I64,
        13 => Numeric::U64,
        _ => return None,
    })
}

/// A numeric sub-element's values.
fn numbers(cursor: &mut ByteCursor<'_>, what: &str) -> Result<Vec<f64>, ReadError> {
    let at = cursor.offset();
    let (kind, length, small) = tag(cursor)?;
    let data = body(cursor, length, small, what)?;
    let n = numeric(kind)
        .ok_or_else(|| cursor.error_at(at, format!("{what}: data type {kind} is not numeric")))?;
    if length % n.size() != 0 {
        return Err(cursor.error_at(
            at,
            format!(
                "{what}: {length} bytes are not whole values of {} bytes",
                n.size()
            ),
        ));
    }
    let mut out = Vec::with_capacity(length / n.size());
    n.decode_into(data, cursor.big_endian, &mut out);
    Ok(out)
}

/// A text sub-element (miINT8, miUINT8, miUTF8 or miUINT16/miUTF16 for char arrays).
fn text(cursor: &mut ByteCursor<'_>, what: &str) -> Result<String, ReadError> {
    let (kind, length, small) = tag(cursor)?;
    let data = body(cursor, length, small, what)?;
    Ok(match kind {
        4 | 17 => {
            let units: Vec<u16> = data
                .chunks_exact(2)
                .map(|b| Numeric::U16.decode(b, cursor.big_endian) as u16)
                .collect();
            String::from_utf16_lossy(&units)
        }
        _ => String::from_utf8_lossy(data).into_owned(),
    })
}

/// A matrix element's body (`base`: its file offset, for errors).
fn matrix(data: &[u8], base: usize, big_endian: bool) -> Result<Variable, ReadError> {
    let mut cursor = ByteCursor::new(data, base, "MAT");
    cursor.big_endian = big_endian;
    if data.is_empty() {
        return Ok(Variable {
            name: String::new(),
            value: Value::Other,
        });
    }
    let flags = numbers(&mut cursor, "array flags")?;
    let flags = flags.first().copied().unwrap_or(0.0) as u32;
    let (class, complex) = (flags & 0xFF, flags & 0x800 != 0);
    let dims: Vec<usize> = numbers(&mut cursor, "dimensions")?
        .into_iter()
        .map(|d| d as usize)
        .collect();
    let name = text(&mut cursor, "array name")?;
    let value = match class {
        6..=15 if !complex => {
            let values = numbers(&mut cursor, &format!("variable {name}: real part"))?;
            let expected: usize = dims.iter().product();
            if values.len() != expected {
                return Err(ReadError::BadChannel {
                    format: "MAT",
                    channel: name,
                    reason: format!(
                        "{} values for dimensions {dims:?} ({expected})",
                        values.len()
                    ),
                });
            }
            Value::Numeric { dims, values }
        }
        4 => Value::Text(text(&mut cursor, &format!("variable {name}"))?),
        2 if dims.iter().product::<usize>() == 1 => Value::Struct(fields(&mut cursor, &name)?),
        _ => Value::Other,
    };
    Ok(Variable { name, value })
}

/// A 1×1 struct's fields.
fn fields(cursor: &mut ByteCursor<'_>, name: &str) -> Result<Vec<Variable>, ReadError> {
    let width = numbers(cursor, &format!("struct {name}: field name length"))?
        .first()
        .copied()
        .unwrap_or(0.0) as usize;
    let (_, length, small) = tag(cursor)?;
    let names = body(
        cursor,
        length,
        small,
        &format!("struct {name}: field names"),
    )?;
    let mut out = Vec::new();
    for raw in names.chunks(width.max(1)) {
        let field = String::from_utf8_lossy(raw)
            .trim_end_matches('\0')
            .to_owned();
        let at = cursor.offset();
        let (kind, length, small) = tag(cursor)?;
        if kind != MI_MATRIX {
            return Err(cursor.error_at(
                at,
                format!("struct {name}, field {field}: type {kind}, not a matrix"),
            ));
        }
        let data = body(
            cursor,
            length,
            small,
            &format!("struct {name}, field {field}"),
        )?;
        let mut variable = matrix(data, at + 8, cursor.big_endian)?;
        variable.name = field;
        out.push(variable);
    }
    Ok(out)
}

/// A scalar named as a sample rate (or a time step), as a rate in Hz.
fn rate_of(variables: &[Variable]) -> Option<f64> {
    variables.iter().find_map(|v| match &v.value {
        Value::Numeric { values, .. } if values.len() == 1 => {
            let name = v.name.to_ascii_lowercase();
            if RATE_NAMES.contains(&name.as_str()) {
                Some(values[0])
            } else if name == "dt" {
                Some(1.0 / values[0])
            } else {
                None
            }
        }
        _ => None,
    })
}

fn unit_of(variables: &[Variable]) -> Option<String> {
    variables.iter().find_map(|v| match &v.value {
        Value::Text(t) if v.name == "unit" || v.name == "units" => Some(t.trim().to_owned()),
        _ => None,
    })
}

/// The channels of `variables` in `group`, with the rate and unit found beside them.
fn collect(variables: Vec<Variable>, group: Option<&str>, rate: Option<f64>, out: &mut Recording) {
    let rate = rate_of(&variables).or(rate);
    let unit = unit_of(&variables);
    for variable in variables {
        let mut push = |name: String, samples: Vec<f64>| {
            out.channels.push(RecordedChannel {
                group: group.map(str::to_owned),
                sample_rate_hz: rate,
                unit: unit.clone(),
                ..RecordedChannel::new(name, samples)
            });
        };
        match variable.value {
            Value::Numeric { dims, values } if values.len() > 1 => {
                let rows = dims.first().copied().unwrap_or(1);
                if dims.len() == 2 && rows > 1 && dims[1] > 1 {
                    for (k, column) in values.chunks(rows).enumerate() {
                        push(format!("{}[{k}]", variable.name), column.to_vec());
                    }
                } else if dims.len() <= 2 {
                    push(variable.name, values);
                }
            }
            Value::Struct(fields) if group.is_none() => {
                collect(fields, Some(&variable.name), rate, out);
            }
            _ => {}
        }
    }
}

fn channels(variables: Vec<Variable>) -> Recording {
    let mut recording = Recording::default();
    collect(variables, None, None, &mut recording);
    recording
}
