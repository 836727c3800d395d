//! A gRPC log sink whose connection state the replay sink can watch.
//!
//! Measured on rerun 0.36.3: `connect_grpc` to a port where no viewer
//! listens returns `Ok`, retries forever in the background, and `log`
//! blocks for good once the client's 100-message queue (≈ 100 MiB) is full;
//! the SDK's own `GrpcSink` hides the client, so its state cannot be read
//! once the sink is inside a `RecordingStream`. Here the
//! [`re_grpc_client`] client is shared between the log sink and
//! [`WatchedGrpc`], which:
//!
//! * waits (bounded by a timeout) for the client to report
//!   `Connected` before any data is sent, and fails with a clear error
//!   otherwise ([`WatchedGrpc::connect`]);
//! * is polled on every frame ([`WatchedGrpc::check`]), so a viewer that
//!   went away stops the replay with an error instead of a hang;
//! * after the final flush, probes the viewer with a fresh connection
//!   ([`WatchedGrpc::probe`]): a flush completes once data is handed to the
//!   HTTP/2 stream, even if the viewer has just died;
//! * bounds the client's flush-on-drop wait: `connect_timeout_on_flush` is
//!   the connect timeout, not the SDK's 5 s.

use std::sync::Arc;
use std::time::{Duration, Instant};

use rerun::external::re_grpc_client::write::{Client, ClientConnectionState, Options};
use rerun::external::re_uri::{ProxyUri, RedapUri};
use rerun::log::ChunkBatcherConfig;
use rerun::log::LogMsg;
use rerun::sink::{LogSink, SinkFlushError};

/// The Rerun viewer's default gRPC proxy address.
pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// How often the connection state is polled while waiting.
const POLL: Duration = Duration::from_millis(20);

/// Why no viewer connection could be made.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error("`{url}` is not a Rerun gRPC proxy URL (expected e.g. `{DEFAULT_URL}`): {detail}")]
    BadUrl { url: String, detail: String },
    #[error(
        "no Rerun viewer answered at {url} within {timeout_s:.1} s; start one with `rerun` \
         (pip install rerun-sdk==0.36.3) or save to a file instead"
    )]
    NotConnected { url: String, timeout_s: f64 },
    #[error("the connection to the Rerun viewer at {url} failed: {detail}")]
    Failed { url: String, detail: String },
}

/// A connected gRPC client, shared with the [`LogSink`] given to the
/// recording stream.
#[derive(Clone)]
pub struct WatchedGrpc {
    client: Arc<Client>,
    url: String,
}

impl std::fmt::Debug for WatchedGrpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WatchedGrpc")
            .field("url", &self.url)
            .field("status", &self.status())
            .finish()
    }
}

impl WatchedGrpc {
    /// Connect to `url` and wait at most `timeout` for the connection.
    pub fn connect(url: &str, timeout: Duration) -> Result<Self, ConnectError> {
        let bad = |detail: String| ConnectError::BadUrl { url: url.to_string(), detail };
        let uri = match url.parse::<RedapUri>() {
            Ok(RedapUri::Proxy(uri)) => uri,
            Ok(other) => return Err(bad(format!("`{other}` is not a /proxy endpoint"))),
            Err(e) => return Err(bad(e.to_string())),
        };
        Self::connect_uri(uri, url, timeout)
    }

    fn connect_uri(uri: ProxyUri, url: &str, timeout: Duration) -> Result<Self, ConnectError> {
        let options = Options { connect_timeout_on_flush: timeout, ..Options::default() };
        let watched = Self { client: Arc::new(Client::new(uri, options)), url: url.to_string() };
        let start = Instant::now();
        loop {
            match watched.client.status() {
                ClientConnectionState::Connected => return Ok(watched),
                ClientConnectionState::Disconnected(result) => {
                    let detail = match result {
                        Ok(()) => "closed by the viewer".to_string(),
                        Err(e) => e.to_string(),
                    };
                    return Err(ConnectError::Failed { url: url.to_string(), detail });
                }
                ClientConnectionState::Connecting { .. } if start.elapsed() >= timeout => {
                    return Err(ConnectError::NotConnected {
                        url: url.to_string(),
                        timeout_s: timeout.as_secs_f64(),
                    });
                }
                ClientConnectionState::Connecting { .. } => std::thread::sleep(POLL),
            }
        }
    }

    pub fn url(&self) -> &str {
        &self.url
    }

    pub fn status(&self) -> ClientConnectionState {
        self.client.status()
    }

    /// `Ok` while connected; an error once the viewer has gone.
    pub fn check(&self) -> Result<(), ConnectError> {
        match self.client.status() {
            ClientConnectionState::Connected => Ok(()),
            ClientConnectionState::Connecting { .. } => Err(ConnectError::Failed {
                url: self.url.clone(),
                detail: "not connected".to_string(),
            }),
            ClientConnectionState::Disconnected(result) => Err(ConnectError::Failed {
                url: self.url.clone(),
                detail: match result {
                    Ok(()) => "the viewer closed the connection".to_string(),
                    Err(e) => e.to_string(),
                },
            }),
        }
    }

    /// A flush only means the messages were handed to the HTTP/2 stream,
    /// not that a viewer got them, and a viewer that died is noticed only
    /// when the stream errors. So after the final flush, check that a
    /// viewer still answers at the URL with a fresh connection.
    pub fn probe(&self, timeout: Duration) -> Result<(), ConnectError> {
        self.check()?;
        Self::connect(&self.url, timeout).map(drop).map_err(|e| match e {
            ConnectError::NotConnected { url, .. } => ConnectError::Failed {
                url,
                detail: "the viewer no longer answers; data sent since it went may be lost"
                    .to_string(),
            },
            other => other,
        })
    }

    /// The log sink to hand to a `RecordingStream`.
    pub fn log_sink(&self) -> Box<dyn LogSink> {
        Box::new(SharedGrpcSink(self.client.clone()))
    }
}

/// The SDK's `GrpcSink`, with the client shared.
struct SharedGrpcSink(Arc<Client>);

impl LogSink for SharedGrpcSink {
    fn send(&self, msg: LogMsg) {
        self.0.send_blocking(msg);
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        self.0.flush_blocking(timeout).map_err(|e| SinkFlushError::failed(e.to_string()))
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        // As the SDK's GrpcSink: a live stream.
        ChunkBatcherConfig::LOW_LATENCY
    }
}
