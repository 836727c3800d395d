//! Random-access byte sources the reader pulls from: a file on disk or a
//! buffer in memory, and record framing over them.
//!
//! Invariant: nothing is read or allocated from a length found in the file
//! before it is checked against the bytes the source actually holds
//! ([`frame_head`]), and a body larger than the caller's cap is refused
//! before it is read ([`read_body`]); so memory is bounded by the cap, not
//! by the file.

use std::io::{Read, Seek, SeekFrom};

use crate::layout::{FRAME_LEN, FrameError};

/// Bytes that can be read at any offset.
pub(crate) trait Source {
    /// Total length in bytes.
    fn len(&self) -> u64;
    /// Fill `buf` from `offset`; the range is within [`Source::len`].
    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()>;
}

impl Source for &[u8] {
    fn len(&self) -> u64 {
        <[u8]>::len(self) as u64
    }

    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        let at = usize::try_from(offset).map_err(std::io::Error::other)?;
        let bytes = at
            .checked_add(buf.len())
            .and_then(|end| self.get(at..end))
            .ok_or_else(|| std::io::Error::from(std::io::ErrorKind::UnexpectedEof))?;
        buf.copy_from_slice(bytes);
        Ok(())
    }
}

/// A file read in place: only what the reader asks for is in memory.
pub(crate) struct FileSource {
    file: std::fs::File,
    len: u64,
    /// Where the file's cursor is, to skip a seek on sequential reads.
    position: u64,
}

impl FileSource {
    pub(crate) fn new(file: std::fs::File, len: u64) -> Self {
        Self { file, len, position: 0 }
    }
}

impl Source for FileSource {
    fn len(&self) -> u64 {
        self.len
    }

    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        if offset != self.position {
            self.file.seek(SeekFrom::Start(offset))?;
        }
        // Position unknown if the read fails part-way.
        self.position = u64::MAX;
        self.file.read_exact(buf)?;
        self.position = offset + buf.len() as u64;
        Ok(())
    }
}

/// Why a record could not be framed or read from a source.
#[derive(Debug, thiserror::Error)]
pub(crate) enum SourceError {
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error("record body of {len} bytes over the {cap}-byte limit")]
    OverCap { len: u64, cap: u64 },
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// The framing of one record: opcode and where its body lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FrameHead {
    pub(crate) opcode: u8,
    pub(crate) body_start: u64,
    pub(crate) body_len: u64,
}

impl FrameHead {
    /// Offset just after the record.
    pub(crate) fn next(&self) -> u64 {
        self.body_start + self.body_len
    }
}

/// Frame the record at `at`, whose body must end by `end` (≤ the source's
/// length).
pub(crate) fn frame_head(
    src: &mut dyn Source,
    at: u64,
    end: u64,
) -> Result<FrameHead, SourceError> {
    let end = end.min(src.len());
    let available = end.saturating_sub(at);
    if available < FRAME_LEN as u64 {
        return Err(FrameError::ShortHeader { available: available as usize }.into());
    }
    let mut head = [0u8; FRAME_LEN];
    src.read_at(at, &mut head)?;
    let mut len = [0u8; 8];
    len.copy_from_slice(&head[1..]);
    let body_len = u64::from_le_bytes(len);
    let body_start = at + FRAME_LEN as u64;
    let remaining = end - body_start;
    if body_len > remaining {
        return Err(FrameError::TooLong {
            claimed: body_len,
            available: usize::try_from(remaining).unwrap_or(usize::MAX),
        }
        .into());
    }
    Ok(FrameHead { opcode: head[0], body_start, body_len })
}

/// Read the first `min(len, body_len)` bytes of a framed body.
pub(crate) fn read_prefix(
    src: &mut dyn Source,
    head: &FrameHead,
    len: u64,
) -> Result<Vec<u8>, SourceError> {
    let n = usize::try_from(len.min(head.body_len)).map_err(std::io::Error::other)?;
    let mut buf = vec![0u8; n];
    src.read_at(head.body_start, &mut buf)?;
    Ok(buf)
}

/// Read a framed body whole, refusing one over `cap` bytes.
pub(crate) fn read_body(
    src: &mut dyn Source,
    head: &FrameHead,
    cap: u64,
) -> Result<Vec<u8>, SourceError> {
    if head.body_len > cap {
        return Err(SourceError::OverCap { len: head.body_len, cap });
    }
    read_prefix(src, head, head.body_len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_head_bounds_lengths_by_the_bytes_present() {
        for len in [u64::MAX, 1 << 40, 11] {
            let mut buf = vec![0x06u8];
            buf.extend_from_slice(&len.to_le_bytes());
            buf.extend_from_slice(&[0u8; 10]);
            let mut src: &[u8] = &buf;
            assert!(matches!(
                frame_head(&mut src, 0, u64::MAX),
                Err(SourceError::Frame(FrameError::TooLong { claimed, available: 10 })) if claimed == len
            ));
        }
        let mut buf = vec![0x0fu8];
        buf.extend_from_slice(&4u64.to_le_bytes());
        buf.extend_from_slice(&[1, 2, 3, 4, 5]);
        let mut src: &[u8] = &buf;
        let head = frame_head(&mut src, 0, u64::MAX).unwrap();
        assert_eq!(head, FrameHead { opcode: 0x0f, body_start: 9, body_len: 4 });
        assert_eq!(read_body(&mut src, &head, 4).unwrap(), vec![1, 2, 3, 4]);
        assert!(matches!(read_body(&mut src, &head, 3), Err(SourceError::OverCap { .. })));
        // The body must end by `end`, not just by the buffer's end.
        assert!(frame_head(&mut src, 0, 12).is_err());
        assert!(matches!(
            frame_head(&mut src, 10, u64::MAX),
            Err(SourceError::Frame(FrameError::ShortHeader { available: 4 }))
        ));
    }
}
