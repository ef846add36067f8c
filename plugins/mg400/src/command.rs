//! Typed commands and their wire text.

/// The TCP port a command goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    /// 29999: settings and queries, one reply per command.
    Dashboard,
    /// 30003: motion commands (queued by the controller), one reply per command.
    Motion,
}

impl Port {
    /// The port number on the controller.
    pub fn number(self) -> u16 {
        match self {
            Port::Dashboard => 29999,
            Port::Motion => 30003,
        }
    }
}

/// A Cartesian tool pose in the robot base frame: x, y, z in mm, r (rotation about z) in
/// degrees — the MG400's four axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ToolPose {
    /// x, mm.
    pub x: f64,
    /// y, mm.
    pub y: f64,
    /// z, mm.
    pub z: f64,
    /// Rotation about z, degrees.
    pub r: f64,
}

/// A command to the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Power the motors and release the brakes.
    EnableRobot,
    /// Power the motors off.
    DisableRobot,
    /// Clear the controller's alarms.
    ClearError,
    /// Stop and clear the motion queue.
    ResetRobot,
    /// Stop at once and disable the motors; the controller then raises an alarm that
    /// `ClearError()` clears before the robot can be enabled again.
    EmergencyStop,
    /// Global speed ratio, percent (1–100).
    SpeedFactor(u8),
    /// Set a controller digital output (index from 1) on or off.
    Do {
        /// Output index (1–24 on the MG400 controller).
        index: u8,
        /// On (`1`) or off (`0`).
        on: bool,
    },
    /// Set a tool digital output (index from 1) on or off.
    ToolDo {
        /// Tool output index (1–2).
        index: u8,
        /// On or off.
        on: bool,
    },
    /// Query the robot mode.
    RobotMode,
    /// Query the tool pose.
    GetPose,
    /// Query the active error codes.
    GetErrorId,
    /// Joint-interpolated move to a Cartesian pose.
    MovJ(ToolPose),
    /// Straight-line move to a Cartesian pose.
    MovL(ToolPose),
    /// Block the motion port's reply until the queue has run.
    Sync,
}

impl Command {
    /// The command's name as Dobot spells it.
    pub fn name(&self) -> &'static str {
        match self {
            Command::EnableRobot => "EnableRobot",
            Command::DisableRobot => "DisableRobot",
            Command::ClearError => "ClearError",
            Command::ResetRobot => "ResetRobot",
            Command::EmergencyStop => "EmergencyStop",
            Command::SpeedFactor(_) => "SpeedFactor",
            Command::Do { .. } => "DO",
            Command::ToolDo { .. } => "ToolDO",
            Command::RobotMode => "RobotMode",
            Command::GetPose => "GetPose",
            Command::GetErrorId => "GetErrorID",
            Command::MovJ(_) => "MovJ",
            Command::MovL(_) => "MovL",
            Command::Sync => "Sync",
        }
    }

    /// The port it goes to.
    pub fn port(&self) -> Port {
        match self {
            Command::MovJ(_) | Command::MovL(_) | Command::Sync => Port::Motion,
            _ => Port::Dashboard,
        }
    }

    /// The exact text sent: `Name(params)`, no terminator; poses with six decimals, speed
    /// factors and outputs as integers.
    pub fn to_wire(&self) -> String {
        let pose = |p: &ToolPose| format!("{:.6},{:.6},{:.6},{:.6}", p.x, p.y, p.z, p.r);
        let params = match self {
            Command::SpeedFactor(n) => n.to_string(),
            Command::Do { index, on } | Command::ToolDo { index, on } => {
                format!("{index},{}", u8::from(*on))
            }
            Command::MovJ(p) | Command::MovL(p) => pose(p),
            _ => String::new(),
        };
        format!("{}({params})", self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_text_follows_dobots_formats() {
        let p = ToolPose {
            x: 20.0,
            y: 280.0,
            z: -60.0,
            r: 200.0,
        };
        assert_eq!(
            Command::MovJ(p).to_wire(),
            "MovJ(20.000000,280.000000,-60.000000,200.000000)"
        );
        assert_eq!(Command::SpeedFactor(50).to_wire(), "SpeedFactor(50)");
        assert_eq!(Command::Do { index: 3, on: true }.to_wire(), "DO(3,1)");
        assert_eq!(
            Command::ToolDo {
                index: 1,
                on: false
            }
            .to_wire(),
            "ToolDO(1,0)"
        );
        assert_eq!(Command::EnableRobot.to_wire(), "EnableRobot()");
        assert_eq!(Command::GetErrorId.to_wire(), "GetErrorID()");
    }

    #[test]
    fn motion_commands_and_sync_go_to_the_motion_port() {
        assert_eq!(Command::Sync.port(), Port::Motion);
        assert_eq!(Command::MovL(ToolPose::default()).port().number(), 30003);
        assert_eq!(Command::RobotMode.port().number(), 29999);
    }
}
