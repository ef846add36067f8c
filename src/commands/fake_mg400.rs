//! `tacpalm fake-mg400`: a fake Dobot MG400 controller on TCP (dashboard, motion and feedback
//! ports, the real protocol, a kinematic robot), for trying clients and the robot path
//! without the robot; faults can be injected. Runs until interrupted (Ctrl-C).

use std::net::IpAddr;

use anyhow::{Context, Result};
use mg400::ToolPose;
use mg400::fake::{FakeConfig, FakeServer, Faults};

/// Options of `fake-mg400`.
#[derive(Debug, Clone, clap::Args)]
pub struct FakeMg400Args {
    /// Address to listen on (keep 127.0.0.1 unless other machines must reach it).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Dashboard port.
    #[arg(long, default_value_t = 29999)]
    pub dashboard_port: u16,
    /// Motion port.
    #[arg(long, default_value_t = 30003)]
    pub motion_port: u16,
    /// Real-time feedback port (a 1440-byte packet every 8 ms).
    #[arg(long, default_value_t = 30004)]
    pub feedback_port: u16,
    /// Where the tool starts: x,y,z (mm), r (°), robot base frame.
    #[arg(long, value_delimiter = ',', default_value = "300,0,0,0")]
    pub home: Vec<f64>,
    /// Fault: enter error mode after moving this many ms.
    #[arg(long)]
    pub error_after_motion_ms: Option<u64>,
    /// Fault: close a command connection after this many replies.
    #[arg(long)]
    pub drop_after_commands: Option<usize>,
    /// Fault: stop the feedback stream after this many packets.
    #[arg(long)]
    pub stall_feedback_after: Option<usize>,
    /// Fault: write every reply this many ms late.
    #[arg(long, default_value_t = 0)]
    pub reply_delay_ms: u64,
    /// Fault: acknowledge ResetRobot() but keep moving (EmergencyStop() still stops).
    #[arg(long)]
    pub ignore_reset: bool,
    /// Fault: refuse DisableRobot() (the robot stays enabled).
    #[arg(long)]
    pub refuse_disable: bool,
}

/// Starts the fake controller and serves until the process is interrupted.
pub fn fake_mg400(args: &FakeMg400Args) -> Result<()> {
    let &[x, y, z, r] = args.home.as_slice() else {
        anyhow::bail!("--home needs four numbers x,y,z,r, got {:?}", args.home);
    };
    let config = FakeConfig {
        home: ToolPose { x, y, z, r },
        host: args.host,
        dashboard_port: args.dashboard_port,
        motion_port: args.motion_port,
        feedback_port: args.feedback_port,
        faults: Faults {
            error_after_motion_ms: args.error_after_motion_ms,
            drop_after_commands: args.drop_after_commands,
            stall_feedback_after: args.stall_feedback_after,
            reply_delay_ms: args.reply_delay_ms,
            ignore_reset: args.ignore_reset,
            refuse_disable: args.refuse_disable,
            ..Faults::default()
        },
        ..FakeConfig::default()
    };
    let server = FakeServer::start(config).with_context(|| {
        format!(
            "cannot listen on {} ports {}/{}/{}: another fake or a real controller's proxy may hold them; pick others with --dashboard-port etc.",
            args.host, args.dashboard_port, args.motion_port, args.feedback_port
        )
    })?;
    println!(
        "fake MG400: dashboard {}, motion {}, feedback {}; Ctrl-C to stop",
        server.dashboard, server.motion, server.feedback
    );
    loop {
        std::thread::park();
    }
}
