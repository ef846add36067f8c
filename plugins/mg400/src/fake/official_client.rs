//! The fake against what Dobot's own Python client for the MG400 sends
//! (`Dobot-Arm/TCP-IP-4Axis-Python`, `dobot_api.py`: `DobotApiDashboard` and
//! `DobotApiMove`, with the formats of `PythonExample.py`), each string exactly as that
//! client builds it (`{:f}` numbers, `{:d}` integers, `str()` of tuples, `Key=value`
//! settings), checked against the reply Dobot's TCP/IP document gives for it.

use super::robot::{FakeRobot, Faults, ROBOT_TYPE_MG400};
use super::{Workspace, kinematics};
use crate::command::ToolPose;
use crate::feedback::Feedback;
use crate::reply::{Reply, parse_reply};

fn robot() -> FakeRobot {
    let home = ToolPose {
        x: 300.0,
        y: 0.0,
        z: 0.0,
        r: 0.0,
    };
    FakeRobot::new(home, Workspace::default(), 300.0, Faults::default())
}

fn ask(r: &mut FakeRobot, text: &str) -> Reply {
    let raw = r.handle(text);
    let reply = parse_reply(&raw).unwrap_or_else(|e| panic!("{text}: {raw}: {e}"));
    assert_eq!(reply.echo, text, "the reply echoes the request");
    reply
}

/// (request as the client sends it, ErrorID, number of values). In order: the robot is
/// enabled first and the alarm commands come last.
const CLIENT: &[(&str, i32, usize)] = &[
    // DobotApiDashboard
    ("EnableRobot()", 0, 0),
    ("EnableRobot(0.1)", 0, 0),
    ("EnableRobot(0.1,0.1,0.1,0.1)", 0, 0),
    ("ClearError()", 0, 0),
    ("ResetRobot()", 0, 0),
    ("SpeedFactor(50)", 0, 0),
    ("User(0)", 0, 0),
    ("Tool(0)", 0, 0),
    ("RobotMode()", 0, 1),
    ("PayLoad(0.200000,0.010000)", 0, 0),
    ("DO(1,1)", 0, 0),
    ("AccJ(50)", 0, 0),
    ("AccL(50)", 0, 0),
    ("SpeedJ(50)", 0, 0),
    ("SpeedL(50)", 0, 0),
    ("Arch(1)", 0, 0),
    ("CP(50)", 0, 0),
    ("LimZ(80)", 0, 0),
    ("RunScript(luaname)", -1, 0), // the fake stores no projects
    ("StopScript()", 0, 0),
    ("PauseScript()", 0, 0),
    ("ContinueScript()", 0, 0),
    ("GetHoldRegs(0,3095,1)", 0, 1),
    ("GetHoldRegs(0,3095,2,U16)", 0, 2),
    ("SetHoldRegs(0,3095,1,6000)", 0, 0),
    ("GetErrorID()", 0, 1),
    ("DOExecute(1,1)", 0, 0),
    ("ToolDO(1,1)", 0, 0),
    ("ToolDOExecute(1,0)", 0, 0),
    ("SetArmOrientation(1)", 0, 0),
    ("SetPayload(0.300000)", 0, 0),
    (
        "PositiveSolution(0.100000,0.100000,0.100000,0.100000,1,1)",
        0,
        4,
    ),
    (
        "InverseSolution(300.000000,0.000000,0.000000,0.000000,0,0)",
        0,
        4,
    ),
    ("SetCollisionLevel(1)", 0, 0),
    ("GetAngle()", 0, 4),
    ("GetPose()", 0, 4),
    ("GetPose(User=0,Tool=0)", 0, 4), // Dobot's 4-axis document
    ("ModbusCreate(127.0.0.1,60000,1,1)", 0, 1),
    ("ModbusClose(1)", 0, 0),
    ("GetInBits(0,3000,5)", 0, 5),
    ("GetInRegs(0,4000,3)", 0, 3),
    ("GetCoils(0,1000,3)", 0, 3),
    ("SetCoils(0,1000,3,(1, 0, 1))", 0, 0),
    ("DI(1)", 0, 1), // ToolDI(1) sends this too
    ("ToolDI(1)", 0, 1),
    ("DOGroup(4,1,6,0,2,1,7,0)", 0, 0), // the document's form; the client never sends it
    ("BrakeControl(1,1)", -10000, 0),   // CR only
    ("StartDrag()", 0, 0),
    ("StopDrag()", 0, 0),
    ("LoadSwitch(1)", -10000, 0), // CR only
    ("wait(100)", 0, 0),
    ("pause()", 0, 0),
    ("continue()", 0, 0),
    // DobotApiMove
    ("MovJ(300.000000,0.000000,0.000000,0.000000)", 0, 0),
    ("MovL(300.000000,10.000000,0.000000,0.000000)", 0, 0),
    (
        "MovL(300.000000,10.000000,0.000000,0.000000,User=1,Tool=1,SpeedL=1,AccL=1,CP=1)",
        0,
        0,
    ),
    ("JointMovJ(0.000000,0.000000,0.000000,0.000000)", 0, 0),
    ("RelMovJ(1.000000,0.000000,0.000000,0.000000)", 0, 0),
    ("RelMovL(0.000000,1.000000,0.000000,0.000000)", 0, 0),
    (
        "MovLIO(300.000000,0.000000,0.000000,0.000000,(0, 50, 1, 0),(1, 1, 2, 1))",
        0,
        0,
    ),
    (
        "MovJIO(300.000000,0.000000,0.000000,0.000000,(0, 50, 1, 0))",
        0,
        0,
    ),
    (
        "Arc(300.000000,20.000000,0.000000,0.000000,290.000000,30.000000,0.000000,0.000000)",
        0,
        0,
    ),
    (
        "Circle(300.000000,20.000000,0.000000,0.000000,290.000000,30.000000,0.000000,0.000000,1)",
        0,
        0,
    ),
    ("Circle(1,{300,20,0,0},{290,30,0,0})", 0, 0), // Dobot's 4-axis document
    ("MoveJog(j1+,CoordType=0,User=0,Tool=0)", 0, 0),
    ("MoveJog()", 0, 0),
    ("Sync()", 0, 0),
    ("RelMovJUser(1.000000,0.000000,0.000000,0.000000, 0)", 0, 0),
    ("RelMovLUser(1.000000,0.000000,0.000000,0.000000, 0)", 0, 0),
    ("RelJointMovJ(1.000000,0.000000,0.000000,0.000000)", 0, 0),
    ("MovJExt(300.000000)", -1, 0), // no extension axis
    ("SyncAll()", 0, 0),
    // Commented out in the client, and CR-only in Dobot's documents.
    (
        "ServoJ(0.000000,0.000000,0.000000,0.000000,0.000000,0.000000)",
        -10000,
        0,
    ),
    (
        "ServoP(300.000000,0.000000,0.000000,0.000000,0.000000,0.000000)",
        -10000,
        0,
    ),
    ("StartTrace(trace.json)", -10000, 0),
    ("StartPath(trace.json, 0, 1)", -10000, 0),
    ("StartFCTrace(trace.json)", -10000, 0),
    (
        "RelMovJTool(1.000000,0.000000,0.000000,0.000000,0.000000,0.000000, 0, SpeedJ=50, AccJ=50, User=0)",
        -10000,
        0,
    ),
    ("PowerOn()", -10000, 0),
    // What the client's own bugs send: answered as Dobot's scheme says.
    ("GetInRegs(0,4000,3U)", -30003, 0),
    (
        "InverseSolution(300.000000,0.000000,0.000000,0.000000,0,01'JointNear')",
        -30006,
        0,
    ),
    ("SetPayload(0.300000,0.1,)", -20000, 0),
    (
        "Circle(300.000000,0.000000,0.000000,0.000000,1,SpeedL=R)",
        -30006,
        0,
    ),
    // Last: the alarm and what clears it.
    ("EmergencyStop()", 0, 0),
    ("RobotMode()", 0, 1),
    ("ClearError()", 0, 0),
    ("DisableRobot()", 0, 0),
];

#[test]
fn every_command_of_dobots_python_client_gets_its_documented_reply() {
    let mut r = robot();
    for &(text, id, count) in CLIENT {
        let reply = ask(&mut r, text);
        assert_eq!(
            (reply.error_id, reply.values.len()),
            (id, count),
            "{text}: {reply:?}"
        );
        if id == 0 && count > 0 && !text.starts_with("GetErrorID") {
            assert!(reply.numbers().is_some(), "{text}: {reply:?}");
        }
    }
}

#[test]
fn held_registers_and_coils_read_back_what_was_written() {
    let mut r = robot();
    ask(&mut r, "SetHoldRegs(0,3095,2,{6000,300}, U16)");
    assert_eq!(ask(&mut r, "GetHoldRegs(0,3095,2)").values, ["6000", "300"]);
    ask(&mut r, "SetCoils(0,1000,3,{1,0,1})");
    assert_eq!(ask(&mut r, "GetCoils(0,1000,3)").values, ["1", "0", "1"]);
    assert_eq!(ask(&mut r, "GetHoldRegs(3,3095,1)").error_id, -1); // not created
    assert_eq!(ask(&mut r, "GetHoldRegs(0,3095,5)").error_id, -40003);
}

#[test]
fn get_angle_agrees_with_get_pose_and_the_feedback() {
    let mut r = robot();
    ask(&mut r, "EnableRobot()");
    ask(&mut r, "MovL(250.000000,80.000000,-41.500000,15.000000)");
    for _ in 0..400 {
        r.step(8.0);
    }
    let pose = ask(&mut r, "GetPose()").numbers().unwrap();
    let j = ask(&mut r, "GetAngle()").numbers().unwrap();
    assert!((pose[0] - 250.0).abs() < 1e-6 && (pose[3] - 15.0).abs() < 1e-6);
    let back = kinematics::forward([j[0], j[1], j[2], j[3]]);
    for (a, b) in [back.x, back.y, back.z, back.r].iter().zip(&pose) {
        assert!((a - b).abs() < 1e-4, "{back:?} vs {pose:?}");
    }
    let solved = format!(
        "PositiveSolution({:.6},{:.6},{:.6},{:.6},0,0)",
        j[0], j[1], j[2], j[3]
    );
    let p = ask(&mut r, &solved).numbers().unwrap();
    assert!((p[2] - pose[2]).abs() < 1e-4, "{p:?} vs {pose:?}");
    let f = Feedback::parse(&r.feedback(0).encode()).unwrap();
    assert!((f.joints_deg[1] - j[1]).abs() < 1e-4, "{f:?}");
}

#[test]
fn the_feedback_packet_says_mg400() {
    let r = robot();
    let f = Feedback::parse(&r.feedback(0).encode()).unwrap();
    assert_eq!(f.robot_type, ROBOT_TYPE_MG400);
    assert_eq!(f.robot_type, 1);
}

#[test]
fn queued_waits_outputs_on_the_way_pauses_and_jogs_run() {
    let mut r = robot();
    ask(&mut r, "EnableRobot()");
    ask(&mut r, "SpeedFactor(10)");
    ask(&mut r, "wait(100)");
    ask(&mut r, "MovLIO(300,40,0,0,{0,50,3,1})");
    for _ in 0..10 {
        r.step(8.0);
    }
    assert_eq!(r.pose().y, 0.0, "still waiting");
    for _ in 0..12 {
        r.step(8.0);
    }
    assert!(r.pose().y > 0.0 && r.feedback(0).digital_outputs & 0b100 == 0);
    ask(&mut r, "pause()");
    let held = r.pose();
    r.step(8.0);
    assert_eq!(r.pose(), held);
    assert_eq!(ask(&mut r, "RobotMode()").values, ["10"]);
    ask(&mut r, "continue()");
    for _ in 0..200 {
        r.step(8.0);
    }
    assert!(
        r.feedback(0).digital_outputs & 0b100 != 0,
        "DO3 set at half way"
    );
    assert!((r.pose().y - 40.0).abs() < 1e-9);
    ask(&mut r, "SpeedFactor(100)");
    ask(&mut r, "MoveJog(z+)");
    assert_eq!(ask(&mut r, "RobotMode()").values, ["11"]);
    for _ in 0..50 {
        r.step(8.0);
    }
    ask(&mut r, "MoveJog()");
    assert!(r.pose().z > 10.0, "{:?}", r.pose());
    assert_eq!(ask(&mut r, "RobotMode()").values, ["5"]);
    // JointMovJ goes where the joints say.
    ask(&mut r, "JointMovJ(10,20,30,0)");
    assert_eq!(ask(&mut r, "JointMovJ(0,90,0,0)").error_id, -40002);
    for _ in 0..400 {
        r.step(8.0);
    }
    let j = ask(&mut r, "GetAngle()").numbers().unwrap();
    assert!(
        (j[0] - 10.0).abs() < 1e-6 && (j[2] - 30.0).abs() < 1e-6,
        "{j:?}"
    );
}
