//! Bounded record framing and pre-validation of record layouts.
//!
//! Invariant: nothing here panics or allocates from a length read out of
//! the file; every length is checked against the bytes actually present.
//! `mcap::parse_record` reserves memory for a string as soon as it reads
//! the string's `u32` length, so a corrupt length could ask for 4 GiB and
//! abort the process. [`prevalidate`] walks the variable-length fields of
//! the record types we parse and rejects a body whose strings, maps or
//! byte arrays do not fit in it, before the body reaches the parser.

use mcap::records::op;

/// Size of a record's framing: opcode (1 byte) + body length (u64 LE).
pub(crate) const FRAME_LEN: usize = 9;

/// A record framed out of a byte buffer.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Framed<'a> {
    pub opcode: u8,
    pub body: &'a [u8],
}

/// Why a record could not be framed at some offset.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Fewer than 9 bytes remain for opcode and length.
    #[error("record header needs 9 bytes, {available} remain")]
    ShortHeader { available: usize },
    /// The length field claims more bytes than remain.
    #[error("record claims {claimed} bytes, {available} remain")]
    TooLong { claimed: u64, available: usize },
}

/// Why a record body's variable-length fields do not fit in it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error("length field at +{at} cut off")]
    LengthCutOff { at: usize },
    #[error("field at +{at} claims {claimed} bytes, {available} remain")]
    FieldTooLong { at: usize, claimed: u32, available: usize },
    #[error("needs {needed} bytes, has {available}")]
    TooShort { needed: usize, available: usize },
    #[error("map at +{at} overruns its length")]
    MapOverrun { at: usize },
}

fn read_u64(buf: &[u8], at: usize) -> Option<u64> {
    let bytes: [u8; 8] = buf.get(at..at.checked_add(8)?)?.try_into().ok()?;
    Some(u64::from_le_bytes(bytes))
}

fn read_u32(buf: &[u8], at: usize) -> Option<u32> {
    let bytes: [u8; 4] = buf.get(at..at.checked_add(4)?)?.try_into().ok()?;
    Some(u32::from_le_bytes(bytes))
}

/// Frame the record starting at `at`; returns it and the offset after it.
pub(crate) fn frame_at(buf: &[u8], at: usize) -> Result<(Framed<'_>, usize), FrameError> {
    let available = buf.len().saturating_sub(at);
    let (Some(&opcode), Some(len)) = (buf.get(at), read_u64(buf, at.saturating_add(1))) else {
        return Err(FrameError::ShortHeader { available });
    };
    let body_start = at + FRAME_LEN;
    let remaining = buf.len().saturating_sub(body_start);
    let too_long = FrameError::TooLong { claimed: len, available: remaining };
    let len_usize = usize::try_from(len).map_err(|_| too_long.clone())?;
    if len_usize > remaining {
        return Err(too_long);
    }
    let end = body_start + len_usize;
    let body = buf.get(body_start..end).ok_or(too_long)?;
    Ok((Framed { opcode, body }, end))
}

/// Variable-length field kinds of MCAP records.
#[derive(Clone, Copy)]
enum Field {
    Fixed(usize),
    /// u32 length + bytes.
    Str,
    /// u32 byte length + (Str, Str) pairs.
    StrMap,
    /// u32 byte length + fixed-size entries.
    IntMap,
    /// u32 length + bytes (schema data).
    Bytes32,
}

fn layout(opcode: u8) -> Option<&'static [Field]> {
    use Field::*;
    Some(match opcode {
        op::HEADER => &[Str, Str],
        op::SCHEMA => &[Fixed(2), Str, Str, Bytes32],
        op::CHANNEL => &[Fixed(4), Str, Str, StrMap],
        op::MESSAGE => &[Fixed(22)],
        op::CHUNK => &[Fixed(28), Str, Fixed(8)],
        op::CHUNK_INDEX => &[Fixed(32), IntMap, Fixed(8), Str, Fixed(16)],
        op::STATISTICS => &[Fixed(42), IntMap],
        op::METADATA => &[Str, StrMap],
        op::METADATA_INDEX => &[Fixed(16), Str],
        op::FOOTER => &[Fixed(20)],
        op::DATA_END => &[Fixed(4)],
        _ => return None,
    })
}

/// Skip a u32-length-prefixed run at `at`; the offset after it.
fn skip_len32(body: &[u8], at: usize) -> Result<usize, LayoutError> {
    let len = read_u32(body, at).ok_or(LayoutError::LengthCutOff { at })?;
    let start = at + 4;
    let end = start.checked_add(len as usize).filter(|&e| e <= body.len()).ok_or(
        LayoutError::FieldTooLong { at, claimed: len, available: body.len().saturating_sub(start) },
    )?;
    Ok(end)
}

/// Check that the variable-length fields of a record of type `opcode` fit
/// in `body`. Records of other types pass unchecked (we do not parse them).
pub(crate) fn prevalidate(opcode: u8, body: &[u8]) -> Result<(), LayoutError> {
    let Some(fields) = layout(opcode) else { return Ok(()) };
    let mut at = 0usize;
    for field in fields {
        at = match *field {
            Field::Fixed(n) => {
                let end = at + n;
                if end > body.len() {
                    return Err(LayoutError::TooShort { needed: end, available: body.len() });
                }
                end
            }
            Field::Str | Field::Bytes32 | Field::IntMap => skip_len32(body, at)?,
            Field::StrMap => {
                let end = skip_len32(body, at)?;
                let mut inner = at + 4;
                while inner < end {
                    inner = skip_len32(body, inner)?;
                    inner = skip_len32(body, inner)?;
                }
                if inner != end {
                    return Err(LayoutError::MapOverrun { at });
                }
                end
            }
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rejects_huge_lengths_without_overflow() {
        for len in [u64::MAX, u64::MAX - 1, 1 << 40, 100] {
            let mut buf = vec![op::CHUNK];
            buf.extend_from_slice(&len.to_le_bytes());
            buf.extend_from_slice(&[0u8; 10]);
            assert!(
                matches!(frame_at(&buf, 0), Err(FrameError::TooLong { claimed, .. }) if claimed == len)
            );
        }
        assert!(matches!(frame_at(&[1, 2, 3], 0), Err(FrameError::ShortHeader { available: 3 })));
        assert!(matches!(frame_at(&[1, 2, 3], 10), Err(FrameError::ShortHeader { available: 0 })));
    }

    #[test]
    fn frame_reads_exact_body() {
        let mut buf = vec![op::DATA_END];
        buf.extend_from_slice(&4u64.to_le_bytes());
        buf.extend_from_slice(&[9, 9, 9, 9, 7]);
        let (rec, next) = frame_at(&buf, 0).unwrap();
        assert_eq!((rec.opcode, rec.body, next), (op::DATA_END, &[9u8, 9, 9, 9][..], 13));
    }

    #[test]
    fn prevalidate_catches_oversized_strings() {
        // Header: profile "ab", library with a 4 GiB length.
        let mut body = 2u32.to_le_bytes().to_vec();
        body.extend_from_slice(b"ab");
        body.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(prevalidate(op::HEADER, &body).is_err());
        let mut good = 2u32.to_le_bytes().to_vec();
        good.extend_from_slice(b"ab");
        good.extend_from_slice(&0u32.to_le_bytes());
        assert!(prevalidate(op::HEADER, &good).is_ok());
    }
}
