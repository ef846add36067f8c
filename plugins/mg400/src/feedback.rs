//! The real-time feedback packet (port 30004, every 8 ms): 1440 bytes, little-endian. Only
//! the fields the controller side of TacPalm uses are decoded; the byte offsets are Dobot's.

/// Length of a feedback packet, bytes.
pub const FEEDBACK_LEN: usize = 1440;
/// The value Dobot writes at byte 48 of every packet: a framing check.
pub const TEST_VALUE: u64 = 0x0123_4567_89AB_CDEF;

mod offset {
    pub const LEN: usize = 0;
    pub const DIGITAL_INPUTS: usize = 8;
    pub const DIGITAL_OUTPUTS: usize = 16;
    pub const ROBOT_MODE: usize = 24;
    pub const TIMESTAMP: usize = 32;
    pub const TEST_VALUE: usize = 48;
    pub const SPEED_SCALING: usize = 64;
    pub const Q_ACTUAL: usize = 432;
    pub const TOOL_VECTOR_ACTUAL: usize = 624;
    pub const TOOL_VECTOR_TARGET: usize = 768;
    pub const RUN_QUEUED_CMD: usize = 1014;
    pub const ENABLE_STATUS: usize = 1026;
    pub const ERROR_STATUS: usize = 1029;
    pub const ROBOT_TYPE: usize = 1031;
}

/// The controller's robot mode (feedback byte 24, and `RobotMode()`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotMode {
    /// 4: motors off.
    Disabled,
    /// 5: enabled, not moving.
    EnabledIdle,
    /// 7: running a motion.
    Running,
    /// 9: in error: read GetErrorID, then ClearError.
    Error,
    /// Any other mode number (initialising, brake open, paused, jogging, …).
    Other(u64),
}

impl RobotMode {
    /// The mode for a mode number.
    pub fn from_number(n: u64) -> Self {
        match n {
            4 => RobotMode::Disabled,
            5 => RobotMode::EnabledIdle,
            7 => RobotMode::Running,
            9 => RobotMode::Error,
            other => RobotMode::Other(other),
        }
    }

    /// Its mode number.
    pub fn number(self) -> u64 {
        match self {
            RobotMode::Disabled => 4,
            RobotMode::EnabledIdle => 5,
            RobotMode::Running => 7,
            RobotMode::Error => 9,
            RobotMode::Other(n) => n,
        }
    }
}

/// The decoded fields of one feedback packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Digital inputs, one bit each (bit 0 = DI1).
    pub digital_inputs: u64,
    /// Digital outputs, one bit each (bit 0 = DO1).
    pub digital_outputs: u64,
    /// The robot mode.
    pub mode: RobotMode,
    /// Controller time, Unix ms.
    pub timestamp_ms: i64,
    /// Speed ratio in effect, percent.
    pub speed_scaling: f64,
    /// Joint angles, degrees (J1–J4; 5 and 6 unused on the MG400).
    pub joints_deg: [f64; 6],
    /// Actual tool pose x, y, z (mm), r (°), then two unused.
    pub tool_actual: [f64; 6],
    /// Target tool pose, same layout.
    pub tool_target: [f64; 6],
    /// The motion queue is running.
    pub queue_running: bool,
    /// The robot is enabled.
    pub enabled: bool,
    /// The controller reports an error.
    pub error: bool,
    /// Robot type code.
    pub robot_type: u8,
}

/// Why bytes are not a feedback packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FeedbackError {
    /// Not 1440 bytes.
    #[error(
        "feedback packet of {0} bytes; the MG400 sends {FEEDBACK_LEN}: the stream is out of step, resynchronise"
    )]
    Length(usize),
    /// The length field disagrees.
    #[error("feedback length field says {0}, not {FEEDBACK_LEN}")]
    LengthField(u16),
    /// The test value at byte 48 is wrong.
    #[error(
        "feedback test value {0:#018x} is not {TEST_VALUE:#018x}: the stream is out of step, resynchronise"
    )]
    TestValue(u64),
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(w)
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_bits(u64_at(b, at))
}

fn six_at(b: &[u8], at: usize) -> [f64; 6] {
    std::array::from_fn(|k| f64_at(b, at + 8 * k))
}

impl Feedback {
    /// Decodes and checks one packet: its length, length field and test value.
    pub fn parse(bytes: &[u8]) -> Result<Self, FeedbackError> {
        if bytes.len() != FEEDBACK_LEN {
            return Err(FeedbackError::Length(bytes.len()));
        }
        let len_field = u16::from_le_bytes([bytes[offset::LEN], bytes[offset::LEN + 1]]);
        if usize::from(len_field) != FEEDBACK_LEN {
            return Err(FeedbackError::LengthField(len_field));
        }
        let test = u64_at(bytes, offset::TEST_VALUE);
        if test != TEST_VALUE {
            return Err(FeedbackError::TestValue(test));
        }
        Ok(Self {
            digital_inputs: u64_at(bytes, offset::DIGITAL_INPUTS),
            digital_outputs: u64_at(bytes, offset::DIGITAL_OUTPUTS),
            mode: RobotMode::from_number(u64_at(bytes, offset::ROBOT_MODE)),
            timestamp_ms: u64_at(bytes, offset::TIMESTAMP) as i64,
            speed_scaling: f64_at(bytes, offset::SPEED_SCALING),
            joints_deg: six_at(bytes, offset::Q_ACTUAL),
            tool_actual: six_at(bytes, offset::TOOL_VECTOR_ACTUAL),
            tool_target: six_at(bytes, offset::TOOL_VECTOR_TARGET),
            queue_running: bytes[offset::RUN_QUEUED_CMD] != 0,
            enabled: bytes[offset::ENABLE_STATUS] != 0,
            error: bytes[offset::ERROR_STATUS] != 0,
            robot_type: bytes[offset::ROBOT_TYPE],
        })
    }

    /// The packet as the controller would send it (bytes 2–7 zero, so clients that read
    /// bytes 0–7 as one integer see 1440; undecoded fields zero).
    pub fn encode(&self) -> [u8; FEEDBACK_LEN] {
        let mut b = [0u8; FEEDBACK_LEN];
        let mut put = |at: usize, v: u64| b[at..at + 8].copy_from_slice(&v.to_le_bytes());
        put(offset::LEN, FEEDBACK_LEN as u64);
        put(offset::DIGITAL_INPUTS, self.digital_inputs);
        put(offset::DIGITAL_OUTPUTS, self.digital_outputs);
        put(offset::ROBOT_MODE, self.mode.number());
        put(offset::TIMESTAMP, self.timestamp_ms as u64);
        put(offset::TEST_VALUE, TEST_VALUE);
        put(offset::SPEED_SCALING, self.speed_scaling.to_bits());
        for (at, six) in [
            (offset::Q_ACTUAL, self.joints_deg),
            (offset::TOOL_VECTOR_ACTUAL, self.tool_actual),
            (offset::TOOL_VECTOR_TARGET, self.tool_target),
        ] {
            for (k, v) in six.iter().enumerate() {
                put(at + 8 * k, v.to_bits());
            }
        }
        b[offset::RUN_QUEUED_CMD] = u8::from(self.queue_running);
        b[offset::ENABLE_STATUS] = u8::from(self.enabled);
        b[offset::ERROR_STATUS] = u8::from(self.error);
        b[offset::ROBOT_TYPE] = self.robot_type;
        b
    }

    /// Digital output `index` (from 1) is on.
    pub fn output(&self, index: u8) -> bool {
        (1..=64).contains(&index) && self.digital_outputs >> (index - 1) & 1 == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Feedback {
        Feedback {
            digital_inputs: 0b10,
            digital_outputs: 0b101,
            mode: RobotMode::Running,
            timestamp_ms: 1_765_800_000_000,
            speed_scaling: 50.0,
            joints_deg: [10.0, 20.0, 30.0, 40.0, 0.0, 0.0],
            tool_actual: [300.0, 0.0, -40.0, 12.5, 0.0, 0.0],
            tool_target: [300.0, 10.0, -40.0, 12.5, 0.0, 0.0],
            queue_running: true,
            enabled: true,
            error: false,
            robot_type: 3,
        }
    }

    #[test]
    fn encode_then_parse_round_trips_and_puts_fields_at_dobots_offsets() {
        let f = sample();
        let b = f.encode();
        assert_eq!(&b[0..8], &1440u64.to_le_bytes());
        assert_eq!(&b[48..56], &TEST_VALUE.to_le_bytes());
        assert_eq!(f64::from_le_bytes(b[624..632].try_into().unwrap()), 300.0);
        assert_eq!(b[1026], 1);
        assert_eq!(Feedback::parse(&b), Ok(f));
        assert!(f.output(1) && !f.output(2) && f.output(3) && !f.output(0));
    }

    #[test]
    fn bad_packets_are_refused_with_the_reason() {
        let mut b = sample().encode();
        assert_eq!(
            Feedback::parse(&b[..1000]),
            Err(FeedbackError::Length(1000))
        );
        b[48] ^= 0xFF;
        assert!(matches!(
            Feedback::parse(&b),
            Err(FeedbackError::TestValue(_))
        ));
        let mut b = sample().encode();
        b[0] = 0;
        assert!(matches!(
            Feedback::parse(&b),
            Err(FeedbackError::LengthField(_))
        ));
    }
}
