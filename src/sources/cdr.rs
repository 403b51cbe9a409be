//! OMG CDR (XCDR1, "plain CDR") as ROS 2 serialises messages: a 4-byte encapsulation header
//! (`00 00` big-endian or `00 01` little-endian, then two option bytes), then the fields in
//! declaration order, each primitive aligned to its own size (8-byte types to 8) **relative to
//! the end of the header**, i.e. offset 4 of the buffer.
//!
//! Strings are a `u32` length that counts the terminating NUL, the bytes and the NUL;
//! sequences are a `u32` element count then the elements. The reader never trusts a length: a
//! count is checked against the bytes left (count · minimum element size) before anything is
//! allocated or sliced. Errors carry the byte offset in the buffer (header included).
//!
//! XCDR2 and parameter-list encodings (`PL_CDR`) are rejected with the representation id found.

use super::error::DecodeError;

/// Length of the encapsulation header.
pub const HEADER_LEN: usize = 4;

/// A CDR reader over one serialised message.
#[derive(Clone, Debug)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    big_endian: bool,
}

macro_rules! read_prim {
    ($name:ident, $t:ty) => {
        #[doc = concat!("Reads an aligned `", stringify!($t), "`.")]
        pub fn $name(&mut self) -> Result<$t, DecodeError> {
            const N: usize = std::mem::size_of::<$t>();
            let b = self.take_aligned(N, stringify!($t))?;
            let mut a = [0u8; N];
            a.copy_from_slice(b);
            Ok(if self.big_endian {
                <$t>::from_be_bytes(a)
            } else {
                <$t>::from_le_bytes(a)
            })
        }
    };
}

impl<'a> CdrReader<'a> {
    /// Reads the encapsulation header and positions after it.
    pub fn new(buf: &'a [u8]) -> Result<Self, DecodeError> {
        if buf.len() < HEADER_LEN {
            return Err(DecodeError::new(
                0,
                format!(
                    "CDR message of {} bytes is shorter than its 4-byte encapsulation header",
                    buf.len()
                ),
            ));
        }
        let big_endian = match (buf[0], buf[1]) {
            (0, 0) => true,
            (0, 1) => false,
            (a, b) => {
                return Err(DecodeError::new(
                    0,
                    format!(
                        "CDR representation id {a:02x} {b:02x}: expected 00 00 (CDR_BE) or 00 01 (CDR_LE); XCDR2 and PL_CDR are not supported"
                    ),
                ));
            }
        };
        Ok(CdrReader {
            buf,
            pos: HEADER_LEN,
            big_endian,
        })
    }

    /// Whether the payload is big-endian.
    pub fn is_big_endian(&self) -> bool {
        self.big_endian
    }

    /// Current byte offset in the buffer (header included).
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// Moves to the next multiple of `n` relative to the end of the header.
    fn align(&mut self, n: usize) -> Result<(), DecodeError> {
        let rel = self.pos - HEADER_LEN;
        let pad = (n - rel % n) % n;
        if pad > self.remaining() {
            return Err(self.eof(pad, "alignment padding"));
        }
        self.pos += pad;
        Ok(())
    }

    fn eof(&self, need: usize, what: &str) -> DecodeError {
        DecodeError::new(
            self.pos as u64,
            format!(
                "CDR message ends: {what} needs {need} bytes, {} left",
                self.remaining()
            ),
        )
    }

    fn take_aligned(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        self.align(n)?;
        self.take(n, what)
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(self.eof(n, what));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    read_prim!(read_u16, u16);
    read_prim!(read_i16, i16);
    read_prim!(read_u32, u32);
    read_prim!(read_i32, i32);
    read_prim!(read_u64, u64);
    read_prim!(read_i64, i64);
    read_prim!(read_f32, f32);
    read_prim!(read_f64, f64);

    /// Reads a `u8`.
    pub fn read_u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1, "u8")?[0])
    }

    /// Reads a `bool` (any non-zero byte is `true`, as ROS 2's deserialisers do).
    pub fn read_bool(&mut self) -> Result<bool, DecodeError> {
        Ok(self.read_u8()? != 0)
    }

    /// Reads a string: `u32` length counting the NUL, bytes, NUL. Accepts a zero length (some
    /// writers emit it for the empty string) and a missing NUL; rejects invalid UTF-8.
    pub fn read_string(&mut self) -> Result<&'a str, DecodeError> {
        let at = self.pos;
        let n = self.read_u32()? as usize;
        if n > self.remaining() {
            return Err(DecodeError::new(
                at as u64,
                format!(
                    "CDR string length {n} exceeds the {} bytes left",
                    self.remaining()
                ),
            ));
        }
        let b = self.take(n, "string")?;
        let b = b.strip_suffix(&[0]).unwrap_or(b);
        std::str::from_utf8(b)
            .map_err(|_| DecodeError::new(at as u64 + 4, "CDR string is not valid UTF-8"))
    }

    /// Reads a sequence length and checks that `len · min_elem_size` bytes remain, so the
    /// caller may allocate `len` elements.
    pub fn read_seq_len(&mut self, min_elem_size: usize) -> Result<usize, DecodeError> {
        let at = self.pos;
        let n = self.read_u32()? as usize;
        if n.saturating_mul(min_elem_size.max(1)) > self.remaining() {
            return Err(DecodeError::new(
                at as u64,
                format!(
                    "CDR sequence of {n} elements (at least {min_elem_size} bytes each) exceeds the {} bytes left",
                    self.remaining()
                ),
            ));
        }
        Ok(n)
    }

    /// Reads a `sequence<uint8>` as a borrowed slice (no copy).
    pub fn read_bytes(&mut self) -> Result<&'a [u8], DecodeError> {
        let n = self.read_seq_len(1)?;
        self.take(n, "byte sequence")
    }
}

/// A CDR writer producing one serialised message (header included).
#[derive(Clone, Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
    big_endian: bool,
}

macro_rules! write_prim {
    ($name:ident, $t:ty) => {
        #[doc = concat!("Writes an aligned `", stringify!($t), "`.")]
        pub fn $name(&mut self, v: $t) {
            const N: usize = std::mem::size_of::<$t>();
            self.align(N);
            if self.big_endian {
                self.buf.extend_from_slice(&v.to_be_bytes());
            } else {
                self.buf.extend_from_slice(&v.to_le_bytes());
            }
        }
    };
}

impl CdrWriter {
    /// A writer with the encapsulation header for the chosen byte order.
    pub fn new(big_endian: bool) -> Self {
        let mut buf = Vec::with_capacity(256);
        buf.extend_from_slice(&[0, if big_endian { 0 } else { 1 }, 0, 0]);
        CdrWriter { buf, big_endian }
    }

    fn align(&mut self, n: usize) {
        let rel = self.buf.len() - HEADER_LEN;
        let pad = (n - rel % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    write_prim!(write_u16, u16);
    write_prim!(write_i16, i16);
    write_prim!(write_u32, u32);
    write_prim!(write_i32, i32);
    write_prim!(write_u64, u64);
    write_prim!(write_i64, i64);
    write_prim!(write_f32, f32);
    write_prim!(write_f64, f64);

    /// Writes a `u8`.
    pub fn write_u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// Writes a `bool` as 0 or 1.
    pub fn write_bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// Writes a string with its NUL terminator.
    pub fn write_string(&mut self, s: &str) {
        self.write_u32((s.len() + 1) as u32);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// Writes a sequence length.
    pub fn write_seq_len(&mut self, n: usize) {
        self.write_u32(n as u32);
    }

    /// Writes a `sequence<uint8>`.
    pub fn write_bytes(&mut self, b: &[u8]) {
        self.write_seq_len(b.len());
        self.buf.extend_from_slice(b);
    }

    /// The serialised message.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

/// `std_msgs/msg/Header`: stamp (`builtin_interfaces/Time`) and frame id.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RosHeader {
    /// Stamp in nanoseconds (`sec · 1e9 + nanosec`).
    pub stamp_ns: i64,
    /// Coordinate frame.
    pub frame_id: String,
}

impl RosHeader {
    /// Reads a header.
    pub fn read(r: &mut CdrReader<'_>) -> Result<Self, DecodeError> {
        let stamp_ns = read_time_ns(r)?;
        let frame_id = r.read_string()?.to_string();
        Ok(RosHeader { stamp_ns, frame_id })
    }

    /// Writes a header.
    pub fn write(&self, w: &mut CdrWriter) {
        write_time_ns(w, self.stamp_ns);
        w.write_string(&self.frame_id);
    }
}

/// Reads a `builtin_interfaces/msg/Time` (`int32 sec`, `uint32 nanosec`) as nanoseconds.
pub fn read_time_ns(r: &mut CdrReader<'_>) -> Result<i64, DecodeError> {
    let sec = r.read_i32()?;
    let nsec = r.read_u32()?;
    Ok(i64::from(sec) * 1_000_000_000 + i64::from(nsec))
}

/// Writes nanoseconds as a `builtin_interfaces/msg/Time` (floor division, so `nanosec` is in
/// `0..1e9` also for negative times).
pub fn write_time_ns(w: &mut CdrWriter, t_ns: i64) {
    let sec = t_ns.div_euclid(1_000_000_000);
    let nsec = t_ns.rem_euclid(1_000_000_000);
    w.write_i32(sec as i32);
    w.write_u32(nsec as u32);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_is_relative_to_the_header() {
        let mut w = CdrWriter::new(false);
        w.write_u8(7);
        w.write_u64(0x0102_0304_0506_0708);
        let b = w.into_bytes();
        // header (4) + u8 (1) + 7 padding + 8 = 20.
        assert_eq!(b.len(), 20);
        assert_eq!(b[12], 0x08);
        let mut r = CdrReader::new(&b).expect("header");
        assert_eq!(r.read_u8().expect("u8"), 7);
        assert_eq!(r.read_u64().expect("u64"), 0x0102_0304_0506_0708);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn big_endian_header_round_trip() {
        let h = RosHeader {
            stamp_ns: -1_500_000_000,
            frame_id: "lidar_top".into(),
        };
        for be in [false, true] {
            let mut w = CdrWriter::new(be);
            h.write(&mut w);
            w.write_f64(2.5);
            let b = w.into_bytes();
            let mut r = CdrReader::new(&b).expect("header");
            assert_eq!(r.is_big_endian(), be);
            assert_eq!(RosHeader::read(&mut r).expect("header"), h);
            assert_eq!(r.read_f64().expect("f64"), 2.5);
        }
    }

    #[test]
    fn hostile_lengths_are_rejected_before_allocation() {
        let mut w = CdrWriter::new(false);
        w.write_u32(u32::MAX);
        let b = w.into_bytes();
        let e = CdrReader::new(&b)
            .expect("header")
            .read_bytes()
            .expect_err("4 GiB claimed");
        assert!(e.what.contains("exceeds"), "{e}");
        assert_eq!(e.offset, 4);
        assert!(CdrReader::new(&[0, 6, 0, 0]).is_err(), "XCDR2 rejected");
        assert!(CdrReader::new(&[0, 1]).is_err());
    }
}
