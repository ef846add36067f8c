//! The Dobot MG400's TCP/IP protocol as plain data and functions, no I/O: what goes out on
//! the dashboard (29999) and motion (30003) ports, what comes back, and the real-time
//! feedback packet of port 30004. Sockets, threads and the ECS plugin build on this.
//!
//! Following Dobot's TCP/IP documentation for the MG400/M1Pro (controller 1.5.4+): commands
//! are ASCII `Name(p1,p2,…)` with no terminator, accepted in any letter case; every reply is
//! one write `ErrorID,{values},Name(params);`, echoing the command; motion parameters go out
//! with six decimals, `SpeedFactor` and `DO` as integers; `Sync()` belongs to the motion
//! port. Feedback packets are 1440 bytes, little-endian, with a fixed test value at byte 48
//! that identifies a well-framed packet. Where the project's notes (`DESIGN.md`) and Dobot's
//! documents agree, both are followed; none disagreed in what this crate covers.
//!
//! - [`command`]: typed commands, which port each goes to, their wire text.
//! - [`reply`]: reply parsing and the ErrorID scheme as typed errors.
//! - [`feedback`]: the feedback packet: parse (with its checks) and encode.
//! - [`client`]: blocking clients with timeouts for the command and feedback ports, and
//!   motion-done detection from feedback.
//! - [`workspace`]: the tool's reachable region.
//! - [`fake`]: a fake controller on TCP with a kinematic robot and injectable faults.

#![warn(missing_docs)]

pub mod client;
pub mod command;
pub mod fake;
pub mod feedback;
pub mod reply;
pub mod workspace;

pub use client::{ClientError, CommandClient, FeedbackClient, motion_done};
pub use command::{Command, Port, ToolPose};
pub use feedback::{FEEDBACK_LEN, Feedback, FeedbackError, RobotMode, TEST_VALUE};
pub use reply::{DobotError, Reply, ReplyError, parse_reply};
pub use workspace::{OutOfReach, Workspace};
