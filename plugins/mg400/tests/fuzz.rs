//! 100 000 random replies and 100 000 random feedback packets through the parsers: none may
//! panic. The inputs are seeded (a 64-bit LCG), so a failure reproduces.

use mg400::{FEEDBACK_LEN, Feedback, RobotMode, parse_reply};

struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 11
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const SEEDS: [&str; 6] = [
    "0,{},EnableRobot();",
    "0,{250.000000,0.000000,50.000000,0.000000,0,0},GetPose();",
    "-10000,{},Mov(-500,100,200,150);",
    "0,{[[],[],[],[],[],[],[]]},GetErrorID();",
    "-40002,{},MovL(20.000000,900.000000,-60.000000,200.000000);",
    "0,{5},RobotMode();",
];
const ALPHABET: &[u8] = b"0123456789-,.{}[]();: abcXYZ\n\x00\xff";

#[test]
fn random_replies_never_panic() {
    let mut rng = Lcg(20261215);
    for i in 0..100_000 {
        let text: String = if i % 2 == 0 {
            // A valid reply with a few bytes changed, cut or repeated.
            let mut b = SEEDS[rng.below(SEEDS.len())].as_bytes().to_vec();
            for _ in 0..1 + rng.below(4) {
                let at = rng.below(b.len());
                match rng.below(3) {
                    0 => b[at] = ALPHABET[rng.below(ALPHABET.len())],
                    1 => b.truncate(at),
                    _ => b.insert(at, ALPHABET[rng.below(ALPHABET.len())]),
                }
                if b.is_empty() {
                    break;
                }
            }
            String::from_utf8_lossy(&b).into_owned()
        } else {
            let n = rng.below(64);
            let b: Vec<u8> = (0..n)
                .map(|_| ALPHABET[rng.below(ALPHABET.len())])
                .collect();
            String::from_utf8_lossy(&b).into_owned()
        };
        if let Ok(r) = parse_reply(&text) {
            let _ = r.check();
            let _ = r.numbers();
        }
    }
}

#[test]
fn random_feedback_packets_never_panic() {
    let mut rng = Lcg(1440);
    let valid = Feedback {
        digital_inputs: 0,
        digital_outputs: 0,
        mode: RobotMode::EnabledIdle,
        timestamp_ms: 0,
        speed_scaling: 100.0,
        joints_deg: [0.0; 6],
        tool_actual: [300.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        tool_target: [300.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        queue_running: false,
        enabled: true,
        error: false,
        robot_type: 0,
    }
    .encode();
    let mut parsed = 0;
    for i in 0..100_000 {
        let bytes: Vec<u8> = match i % 3 {
            // Valid framing, random contents elsewhere: must parse.
            0 => {
                let mut b = valid;
                for _ in 0..64 {
                    let at = 56 + rng.below(FEEDBACK_LEN - 56);
                    b[at] = rng.next() as u8;
                }
                b.to_vec()
            }
            // Any bytes of any length around 1440.
            1 => (0..FEEDBACK_LEN - 8 + rng.below(16))
                .map(|_| rng.next() as u8)
                .collect(),
            // A valid packet with a few random bytes anywhere.
            _ => {
                let mut b = valid;
                for _ in 0..1 + rng.below(3) {
                    let at = rng.below(FEEDBACK_LEN);
                    b[at] = rng.next() as u8;
                }
                b.to_vec()
            }
        };
        if let Ok(f) = Feedback::parse(&bytes) {
            parsed += 1;
            let _ = f.output((i % 70) as u8);
            let _ = f.mode.number();
        }
    }
    // The valid-framing third must all have parsed.
    assert!(parsed >= 100_000 / 3, "{parsed}");
}
