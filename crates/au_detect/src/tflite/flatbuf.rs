//! Just enough of the FlatBuffers wire format to read a TFLite model: tables through their
//! vtables, scalars, strings, vectors of scalars and of tables. Every read is bounds-checked, so a
//! truncated or corrupt file is an error, never a panic.

use super::TfliteError;

/// A table inside the buffer.
#[derive(Clone, Copy)]
pub struct Table<'a> {
    buf: &'a [u8],
    pos: usize,
}

fn bad(what: &str) -> TfliteError {
    TfliteError::Corrupt(what.to_owned())
}

fn read<const N: usize>(buf: &[u8], at: usize) -> Result<[u8; N], TfliteError> {
    buf.get(at..at + N)
        .and_then(|s| s.try_into().ok())
        .ok_or_else(|| bad("offset past the end of the file"))
}

fn u32_at(buf: &[u8], at: usize) -> Result<u32, TfliteError> {
    Ok(u32::from_le_bytes(read(buf, at)?))
}

impl<'a> Table<'a> {
    /// The root table of a buffer.
    pub fn root(buf: &'a [u8]) -> Result<Self, TfliteError> {
        let pos = u32_at(buf, 0)? as usize;
        Table::at(buf, pos)
    }

    fn at(buf: &'a [u8], pos: usize) -> Result<Self, TfliteError> {
        // Check the vtable is readable now, so field lookups only fail on their own data.
        let t = Table { buf, pos };
        let vt = t.vtable()?;
        let _: [u8; 4] = read(buf, vt)?;
        Ok(t)
    }

    fn vtable(&self) -> Result<usize, TfliteError> {
        let soff = i32::from_le_bytes(read(self.buf, self.pos)?);
        let vt = self.pos as i64 - soff as i64;
        usize::try_from(vt).map_err(|_| bad("vtable before the start of the file"))
    }

    /// The absolute position of field `slot`, if present.
    fn field(&self, slot: usize) -> Result<Option<usize>, TfliteError> {
        let vt = self.vtable()?;
        let vt_len = u16::from_le_bytes(read(self.buf, vt)?) as usize;
        let entry = 4 + 2 * slot;
        if entry + 2 > vt_len {
            return Ok(None);
        }
        let off = u16::from_le_bytes(read(self.buf, vt + entry)?) as usize;
        Ok((off != 0).then_some(self.pos + off))
    }

    /// A `u8` / `i8` / `bool` field.
    pub fn u8(&self, slot: usize, default: u8) -> Result<u8, TfliteError> {
        match self.field(slot)? {
            Some(p) => Ok(read::<1>(self.buf, p)?[0]),
            None => Ok(default),
        }
    }

    /// An `i32` field.
    pub fn i32(&self, slot: usize, default: i32) -> Result<i32, TfliteError> {
        match self.field(slot)? {
            Some(p) => Ok(i32::from_le_bytes(read(self.buf, p)?)),
            None => Ok(default),
        }
    }

    /// A `u32` field.
    pub fn u32(&self, slot: usize, default: u32) -> Result<u32, TfliteError> {
        match self.field(slot)? {
            Some(p) => u32_at(self.buf, p),
            None => Ok(default),
        }
    }

    /// A `u64` field.
    pub fn u64(&self, slot: usize, default: u64) -> Result<u64, TfliteError> {
        match self.field(slot)? {
            Some(p) => Ok(u64::from_le_bytes(read(self.buf, p)?)),
            None => Ok(default),
        }
    }

    /// Follows an offset field.
    fn target(&self, slot: usize) -> Result<Option<usize>, TfliteError> {
        match self.field(slot)? {
            Some(p) => Ok(Some(p + u32_at(self.buf, p)? as usize)),
            None => Ok(None),
        }
    }

    /// A sub-table field.
    pub fn table(&self, slot: usize) -> Result<Option<Table<'a>>, TfliteError> {
        match self.target(slot)? {
            Some(p) => Ok(Some(Table::at(self.buf, p)?)),
            None => Ok(None),
        }
    }

    /// A string field.
    pub fn string(&self, slot: usize) -> Result<Option<&'a str>, TfliteError> {
        let Some(bytes) = self.bytes(slot)? else {
            return Ok(None);
        };
        std::str::from_utf8(bytes)
            .map(Some)
            .map_err(|_| bad("a string is not UTF-8"))
    }

    /// A `[ubyte]` vector (or string) field, as a slice of the buffer.
    pub fn bytes(&self, slot: usize) -> Result<Option<&'a [u8]>, TfliteError> {
        let Some(p) = self.target(slot)? else {
            return Ok(None);
        };
        let n = u32_at(self.buf, p)? as usize;
        self.buf
            .get(p + 4..p + 4 + n)
            .map(Some)
            .ok_or_else(|| bad("a vector runs past the end of the file"))
    }

    /// A `[int]` vector field.
    pub fn i32_vec(&self, slot: usize) -> Result<Vec<i32>, TfliteError> {
        let Some(p) = self.target(slot)? else {
            return Ok(Vec::new());
        };
        let n = u32_at(self.buf, p)? as usize;
        let data = self
            .buf
            .get(p + 4..p + 4 + 4 * n)
            .ok_or_else(|| bad("a vector runs past the end of the file"))?;
        Ok(data
            .chunks_exact(4)
            .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }

    /// A `[Table]` vector field.
    pub fn tables(&self, slot: usize) -> Result<Vec<Table<'a>>, TfliteError> {
        let Some(p) = self.target(slot)? else {
            return Ok(Vec::new());
        };
        let n = u32_at(self.buf, p)? as usize;
        if p + 4 + 4 * n > self.buf.len() {
            return Err(bad("a vector runs past the end of the file"));
        }
        (0..n)
            .map(|i| {
                let e = p + 4 + 4 * i;
                Table::at(self.buf, e + u32_at(self.buf, e)? as usize)
            })
            .collect()
    }
}
