//! Blocking clients for the controller's ports, with connect and read timeouts: one for the
//! dashboard or motion port (a command, its one reply), one for the feedback stream. Meant
//! for worker threads; the ECS meets them through channels.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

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

/// A connection to the dashboard or the motion port.
#[derive(Debug)]
pub struct CommandClient {
    addr: SocketAddr,
    timeout: Duration,
    stream: TcpStream,
}

impl CommandClient {
    /// Connects, waiting at most `timeout` for the connection and for each reply.
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<Self, ClientError> {
        Ok(Self {
            addr,
            timeout,
            stream: connect(addr, timeout)?,
        })
    }

    /// Drops the connection and opens a new one.
    pub fn reconnect(&mut self) -> Result<(), ClientError> {
        self.stream = connect(self.addr, self.timeout)?;
        Ok(())
    }

    /// Sends `command` and returns its reply once the ErrorID is 0 and the echo matches.
    pub fn send(&mut self, command: &Command) -> Result<Reply, ClientError> {
        let wire = command.to_wire();
        let reply = self.send_text(&wire)?;
        if !reply.echoes(command.name()) {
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

    /// Sends `text` as it is and parses the reply (no ErrorID or echo check).
    pub fn send_text(&mut self, text: &str) -> Result<Reply, ClientError> {
        let addr = self.addr;
        self.stream
            .write_all(text.as_bytes())
            .map_err(|e| read_error(addr, self.timeout, text, e))?;
        let mut reply = Vec::new();
        let mut chunk = [0u8; 1024];
        // A reply is one write ending in `;`; read until it is complete.
        while !reply.ends_with(b";") {
            let n = self
                .stream
                .read(&mut chunk)
                .map_err(|e| read_error(addr, self.timeout, text, e))?;
            if n == 0 {
                return Err(ClientError::Closed { addr });
            }
            reply.extend_from_slice(&chunk[..n]);
        }
        Ok(parse_reply(&String::from_utf8_lossy(&reply))?)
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

    /// The next packet.
    pub fn next_packet(&mut self) -> Result<Feedback, ClientError> {
        let mut packet = [0u8; FEEDBACK_LEN];
        self.stream
            .read_exact(&mut packet)
            .map_err(|e| read_error(self.addr, self.timeout, "the next feedback packet", e))?;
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
