//! A tiny length-prefixed binary container for trainer states and policy
//! checkpoints: a magic, then named sections of bytes. Every read is checked, so
//! a truncated or foreign file is an error, never a panic.

/// Reading a state or checkpoint failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("not a {expected} (bad magic bytes)")]
    BadMagic { expected: &'static str },
    #[error("truncated data while reading {0}")]
    Truncated(&'static str),
    #[error("corrupt data: {0}")]
    Corrupt(String),
    #[error("missing section `{0}`")]
    MissingSection(String),
}

#[derive(Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.buf.extend_from_slice(b);
    }
    pub fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], StateError> {
        if self.remaining() < n {
            return Err(StateError::Truncated(what));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn u8(&mut self) -> Result<u8, StateError> {
        Ok(self.take(1, "u8")?[0])
    }
    pub fn u64(&mut self) -> Result<u64, StateError> {
        Ok(u64::from_le_bytes(self.take(8, "u64")?.try_into().expect("8 bytes")))
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], StateError> {
        let n = self.u64()? as usize;
        self.take(n, "byte section")
    }
    pub fn f32s_into(&mut self, out: &mut [f32]) -> Result<(), StateError> {
        let b = self.take(4 * out.len(), "f32 array")?;
        for (o, c) in out.iter_mut().zip(b.chunks_exact(4)) {
            *o = f32::from_le_bytes(c.try_into().expect("4 bytes"));
        }
        Ok(())
    }
    pub fn f64s_into(&mut self, out: &mut [f64]) -> Result<(), StateError> {
        let b = self.take(8 * out.len(), "f64 array")?;
        for (o, c) in out.iter_mut().zip(b.chunks_exact(8)) {
            *o = f64::from_le_bytes(c.try_into().expect("8 bytes"));
        }
        Ok(())
    }
}

/// Named sections after an 8-byte magic.
pub struct Container<'a> {
    sections: Vec<(String, &'a [u8])>,
}

pub fn write_container(magic: &[u8; 8], sections: &[(&str, &[u8])]) -> Vec<u8> {
    let mut w = Writer::default();
    w.buf.extend_from_slice(magic);
    w.u64(sections.len() as u64);
    for (name, data) in sections {
        w.bytes(name.as_bytes());
        w.bytes(data);
    }
    let sum = checksum(&w.buf);
    w.u64(sum);
    w.into_bytes()
}

/// FNV-1a over the whole container: flipped or lost bytes are caught before any
/// section is interpreted.
fn checksum(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

impl<'a> Container<'a> {
    pub fn parse(bytes: &'a [u8], magic: &[u8; 8], what: &'static str) -> Result<Self, StateError> {
        if bytes.len() < 8 || &bytes[..8] != magic {
            return Err(StateError::BadMagic { expected: what });
        }
        if bytes.len() < 24 {
            return Err(StateError::Truncated("container"));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        if checksum(body) != u64::from_le_bytes(tail.try_into().expect("8 bytes")) {
            return Err(StateError::Corrupt(format!(
                "{what}: checksum mismatch (truncated or damaged)"
            )));
        }
        let mut r = Reader::new(&body[8..]);
        let n = r.u64()? as usize;
        if n > 1024 {
            return Err(StateError::Corrupt(format!("{n} sections")));
        }
        let mut sections = Vec::with_capacity(n);
        for _ in 0..n {
            let name = String::from_utf8(r.bytes()?.to_vec())
                .map_err(|_| StateError::Corrupt("section name".into()))?;
            let data = r.bytes()?;
            sections.push((name, data));
        }
        Ok(Self { sections })
    }
    pub fn get(&self, name: &str) -> Result<&'a [u8], StateError> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, d)| *d)
            .ok_or_else(|| StateError::MissingSection(name.into()))
    }
}
