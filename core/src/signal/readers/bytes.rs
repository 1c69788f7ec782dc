//! A cursor over a binary file's bytes that knows its offset and byte order, and names the
//! offset in every error.

use super::ReadError;

/// Reads fixed-size numbers and length-prefixed strings, little- or big-endian.
pub(super) struct ByteCursor<'a> {
    bytes: &'a [u8],
    /// The offset of `bytes[0]` in the file, for errors.
    base: usize,
    at: usize,
    pub big_endian: bool,
    format: &'static str,
}

impl<'a> ByteCursor<'a> {
    pub fn new(bytes: &'a [u8], base: usize, format: &'static str) -> Self {
        Self {
            bytes,
            base,
            at: 0,
            big_endian: false,
            format,
        }
    }

    /// The file offset of the next byte.
    pub fn offset(&self) -> usize {
        self.base + self.at
    }

    pub fn position(&self) -> usize {
        self.at
    }

    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }

    /// An error at the cursor's offset.
    pub fn error(&self, reason: impl Into<String>) -> ReadError {
        self.error_at(self.offset(), reason)
    }

    pub fn error_at(&self, offset: usize, reason: impl Into<String>) -> ReadError {
        ReadError::Malformed {
            format: self.format,
            offset,
            reason: reason.into(),
        }
    }

    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ReadError> {
        if n > self.remaining() {
            return Err(self.error(format!(
                "{what}: {n} bytes needed, {} left (the file is truncated)",
                self.remaining()
            )));
        }
        let slice = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(slice)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], ReadError> {
        let mut out = [0; N];
        out.copy_from_slice(self.take(N, what)?);
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    pub fn u32(&mut self, what: &str) -> Result<u32, ReadError> {
        self.array(what).map(u32::from_le_bytes)
    }

    pub fn u64(&mut self, what: &str) -> Result<u64, ReadError> {
        self.array(what).map(u64::from_le_bytes)
    }

    pub fn i64(&mut self, what: &str) -> Result<i64, ReadError> {
        self.array(what).map(i64::from_le_bytes)
    }

    /// A string of `len` UTF-8 bytes.
    pub fn utf8(&mut self, len: usize, what: &str) -> Result<String, ReadError> {
        let at = self.offset();
        let bytes = self.take(len, what)?;
        String::from_utf8(bytes.to_vec())
            .map_err(|e| self.error_at(at, format!("{what}: not UTF-8 ({e})")))
    }
}

/// A number of a binary format's type, as f64, from its bytes in the given order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Numeric {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl Numeric {
    pub fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }

    /// Decodes every value of `bytes` (a whole number of values) onto `out`.
    pub fn decode_into(self, bytes: &[u8], big_endian: bool, out: &mut Vec<f64>) {
        let size = self.size();
        out.extend(bytes.chunks_exact(size).map(|b| self.decode(b, big_endian)));
    }

    /// One value from its `size()` bytes.
    pub fn decode(self, b: &[u8], big_endian: bool) -> f64 {
        let mut raw = [0u8; 8];
        raw[..b.len()].copy_from_slice(b);
        if big_endian {
            raw[..b.len()].reverse();
        }
        let [b0, b1, b2, b3, ..] = raw;
        let four = [b0, b1, b2, b3];
        match self {
            Self::I8 => f64::from(b0 as i8),
            Self::U8 => f64::from(b0),
            Self::I16 => f64::from(i16::from_le_bytes([b0, b1])),
            Self::U16 => f64::from(u16::from_le_bytes([b0, b1])),
            Self::I32 => f64::from(i32::from_le_bytes(four)),
            Self::U32 => f64::from(u32::from_le_bytes(four)),
            Self::F32 => f64::from(f32::from_le_bytes(four)),
            Self::I64 => i64::from_le_bytes(raw) as f64,
            Self::U64 => u64::from_le_bytes(raw) as f64,
            Self::F64 => f64::from_le_bytes(raw),
        }
    }
}
