//! The decoding floor, for `agvtool bench`: a plain iterate-and-parse of
//! every message with the `mcap` crate's `MessageStream` over the file in
//! memory and `serde_json` into untyped values — what any consumer of the
//! format pays, with none of this crate's checks, typing or ordering.

/// What the plain pass saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlainPass {
    pub messages: u64,
    /// Bytes of message payload parsed.
    pub payload_bytes: u64,
}

/// Why the plain pass stopped.
#[derive(Debug, thiserror::Error)]
pub enum PlainError {
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
}

/// Iterate every message of `bytes` and parse its JSON.
pub fn plain_pass(bytes: &[u8]) -> Result<PlainPass, PlainError> {
    let mut pass = PlainPass::default();
    for message in mcap::MessageStream::new(bytes)? {
        let message = message?;
        let value: serde_json::Value = serde_json::from_slice(&message.data)?;
        std::hint::black_box(&value);
        pass.messages += 1;
        pass.payload_bytes += message.data.len() as u64;
    }
    Ok(pass)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plain_pass_counts_every_message_of_a_log() {
        let path = std::env::temp_dir().join(format!("agv-plain-{}.mcap", std::process::id()));
        let mut w = crate::LogWriter::create(&path).unwrap();
        for k in 0..100u64 {
            let sample =
                agv_types::EncoderSample { stamp_ns: k * 1000, left_counter: 1, right_counter: 2 };
            w.write_at(k * 1000, &crate::LogRecord::Encoders(sample)).unwrap();
        }
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        let pass = plain_pass(&bytes).unwrap();
        assert_eq!(pass.messages, 100);
        assert!(pass.payload_bytes > 100 * 20);
        assert!(plain_pass(&bytes[..bytes.len() / 2]).is_err());
    }
}
