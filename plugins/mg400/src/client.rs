//! Blocking clients for the controller's ports, with connect and read timeouts: one for the
//! dashboard or motion port (a command, its one reply), one for the feedback stream. Meant
//! for worker threads; the ECS meets them through channels.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use crate::command::{Command, ToolPose};
use crate::feedback::{FEEDBACK_LEN, Feedback, FeedbackError, RobotMode};
use crate::reply::{DobotError, Reply, ReplyError, parse_reply};

/// What went wrong talking to the controller.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No connection.
    #[error(
        "cannot connect to the MG400 at {addr}: {source}; check the cable, the robot's IP \
         (factory: 192.168.1.6 on LAN1) and that no other program holds the port"
    )]
    Connect {
        /// Where.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// No (complete) answer in time.
    #[error("no answer from the MG400 at {addr} within {timeout_ms} ms to {what}")]
    Timeout {
        /// Where.
        addr: SocketAddr,
        /// How long was waited, ms.
        timeout_ms: u128,
        /// What was waited for.
        what: String,
    },
    /// The controller closed the connection.
    #[error(
        "the MG400 at {addr} closed the connection; reconnect (the controller may have restarted)"
    )]
    Closed {
        /// Where.
        addr: SocketAddr,
    },
    /// Another socket error.
    #[error("talking to the MG400 at {addr}: {source}")]
    Io {
        /// Where.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The reply grew past any real reply's size without its `;`.
    #[error(
        "the MG400 at {addr} sent {bytes} bytes without ending its reply to {what}; \
         a real reply is under {MAX_REPLY_BYTES} bytes: not a Dobot controller, or it is out of step"
    )]
    Oversized {
        /// Where.
        addr: SocketAddr,
        /// How much arrived, bytes.
        bytes: usize,
        /// What was waited for.
        what: String,
    },
    /// The controller answers, but too slowly to be safe.
    #[error("{0}")]
    Slow(String),
    /// The reply was malformed.
    #[error(transparent)]
    Reply(#[from] ReplyError),
    /// The reply echoes another command: the connection is out of step.
    #[error(
        "sent `{sent}` but the reply echoes `{echo}`: the connection is out of step; reconnect"
    )]
    Echo {
        /// What was sent.
        sent: String,
        /// What came back.
        echo: String,
    },
    /// The controller refused the command.
    #[error("`{command}`: {error}")]
    Dobot {
        /// The command sent.
        command: String,
        /// Dobot's reason.
        error: DobotError,
    },
    /// A feedback packet was malformed.
    #[error(transparent)]
    Feedback(#[from] FeedbackError),
}

fn connect(addr: SocketAddr, timeout: Duration) -> Result<TcpStream, ClientError> {
    let stream = TcpStream::connect_timeout(&addr, timeout)
        .map_err(|source| ClientError::Connect { addr, source })?;
    stream
        .set_read_timeout(Some(timeout))
        .and_then(|_| stream.set_write_timeout(Some(timeout)))
        .and_then(|_| stream.set_nodelay(true))
        .map_err(|source| ClientError::Io { addr, source })?;
    Ok(stream)
}

fn read_error(addr: SocketAddr, timeout: Duration, what: &str, e: std::io::Error) -> ClientError {
    match e.kind() {
        ErrorKind::WouldBlock | ErrorKind::TimedOut => ClientError::Timeout {
            addr,
            timeout_ms: timeout.as_millis(),
            what: what.to_string(),
        },
        ErrorKind::UnexpectedEof | ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted => {
            ClientError::Closed { addr }
        }
        _ => ClientError::Io { addr, source: e },
    }
}

/// The longest reply read before giving up, bytes. The longest real replies (`GetErrorID()`
/// with every alarm list full) are a few hundred bytes.
pub const MAX_REPLY_BYTES: usize = 4096;

/// A connection to the dashboard or the motion port. Every reply is read against one deadline
/// (the timeout, from the moment the command was written) and a size cap, so a controller that
/// stalls, trickles or streams cannot hold the caller longer than the timeout. After a reply
/// that did not come, came oversized or echoed another command, the connection is out of step:
/// the next [`send`](Self::send) opens a new one first, so a late reply can never be taken for
/// the answer to a later command.
#[derive(Debug)]
pub struct CommandClient {
    addr: SocketAddr,
    timeout: Duration,
    stream: TcpStream,
    in_step: bool,
    last_latency: Duration,
}

impl CommandClient {
    /// Connects, waiting at most `timeout` for the connection and for each reply.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<Self, ClientError> {
        Ok(Self {
            addr,
            timeout,
            stream: connect(addr, timeout)?,
            in_step: true,
            last_latency: Duration::ZERO,
        })
    }

    /// Drops the connection and opens a new one.
    pub fn reconnect(&mut self) -> Result<(), ClientError> {
        self.stream = connect(self.addr, self.timeout)?;
        self.in_step = true;
        Ok(())
    }

    /// The controller's address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The reply timeout.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// How long the last reply took, from writing the command to its `;`.
    pub fn last_latency(&self) -> Duration {
        self.last_latency
    }

    /// Sends `command` and returns its reply once the ErrorID is 0 and the reply echoes this
    /// very command (its name, letter case aside, and each parameter's value).
    pub fn send(&mut self, command: &Command) -> Result<Reply, ClientError> {
        let wire = command.to_wire();
        let reply = self.send_text(&wire)?;
        if !reply.echoes_wire(&wire) {
            self.in_step = false;
            return Err(ClientError::Echo {
                sent: wire,
                echo: reply.echo,
            });
        }
        reply.check().map_err(|error| ClientError::Dobot {
            command: wire.clone(),
            error,
        })?;
        Ok(reply)
    }

    /// Sends `text` as it is and parses the reply (no ErrorID or echo check). Reconnects first
    /// if the last reply left the connection out of step.
    pub fn send_text(&mut self, text: &str) -> Result<Reply, ClientError> {
        if !self.in_step {
            self.reconnect()?;
        }
        let started = Instant::now();
        let result = self.exchange(text, started + self.timeout);
        self.last_latency = started.elapsed();
        if result.is_err() {
            self.in_step = false;
        }
        Ok(parse_reply(&result?)?)
    }

    /// Writes `text` and reads one reply by `deadline`.
    fn exchange(&mut self, text: &str, deadline: Instant) -> Result<String, ClientError> {
        let (addr, timeout) = (self.addr, self.timeout);
        let timed_out = || ClientError::Timeout {
            addr,
            timeout_ms: timeout.as_millis(),
            what: text.to_string(),
        };
        self.stream
            .write_all(text.as_bytes())
            .map_err(|e| read_error(addr, timeout, text, e))?;
        let mut reply = Vec::new();
        let mut chunk = [0u8; 1024];
        // A reply is one write ending in `;`; read until it is complete.
        while !reply.ends_with(b";") {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(timed_out());
            }
            self.stream
                .set_read_timeout(Some(left))
                .map_err(|source| ClientError::Io { addr, source })?;
            let n = match self.stream.read(&mut chunk) {
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                other => other.map_err(|e| read_error(addr, timeout, text, e))?,
            };
            if n == 0 {
                return Err(ClientError::Closed { addr });
            }
            reply.extend_from_slice(&chunk[..n]);
            if reply.len() > MAX_REPLY_BYTES {
                return Err(ClientError::Oversized {
                    addr,
                    bytes: reply.len(),
                    what: text.to_string(),
                });
            }
        }
        Ok(String::from_utf8_lossy(&reply).into_owned())
    }
}

/// A connection to the real-time feedback port.
#[derive(Debug)]
pub struct FeedbackClient {
    addr: SocketAddr,
    timeout: Duration,
    stream: TcpStream,
}

impl FeedbackClient {
    /// Connects; each packet must arrive within `timeout` (a stalled stream is an error).
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<Self, ClientError> {
        Ok(Self {
            addr,
            timeout,
            stream: connect(addr, timeout)?,
        })
    }

    /// Each packet from now on must arrive whole within `timeout` (the connect timeout may
    /// be longer than the packet rate allows).
    pub fn set_packet_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout.max(Duration::from_millis(1));
    }

    /// The next packet, whole within the timeout (a stream that trickles a few bytes at a
    /// time is as stalled as one that sends nothing).
    pub fn next_packet(&mut self) -> Result<Feedback, ClientError> {
        let what = "the next feedback packet";
        let (addr, timeout) = (self.addr, self.timeout);
        let deadline = Instant::now() + timeout;
        let mut packet = [0u8; FEEDBACK_LEN];
        let mut filled = 0;
        while filled < FEEDBACK_LEN {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ClientError::Timeout {
                    addr,
                    timeout_ms: timeout.as_millis(),
                    what: what.into(),
                });
            }
            self.stream
                .set_read_timeout(Some(left))
                .map_err(|source| ClientError::Io { addr, source })?;
            match self.stream.read(&mut packet[filled..]) {
                Ok(0) => return Err(ClientError::Closed { addr }),
                Ok(n) => filled += n,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(read_error(addr, timeout, what, e)),
            }
        }
        Ok(Feedback::parse(&packet)?)
    }
}

/// True once the robot has finished a motion to `target`: idle again, and its tool within
/// `tolerance_mm` (and a tenth of it in degrees) of the target.
pub fn motion_done(feedback: &Feedback, target: &ToolPose, tolerance_mm: f64) -> bool {
    let [x, y, z, r, ..] = feedback.tool_actual;
    feedback.mode == RobotMode::EnabledIdle
        && ((x - target.x).powi(2) + (y - target.y).powi(2) + (z - target.z).powi(2)).sqrt()
            <= tolerance_mm
        && (r - target.r).abs() <= tolerance_mm / 10.0
}
