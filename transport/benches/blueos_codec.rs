//! Criterion benchmarks of what the console pays to read one vehicle message on each BlueOS
//! carrier: mavlink-server's JSON (`blueos:`) against a raw MAVLink 2 frame (`blueos-raw:`, the
//! same parser as a UDP socket), for ATTITUDE (50 Hz, the stream the autopilot flies on) and
//! HEARTBEAT.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use tether_transport::mavlink::{read_frames_for_bench, read_json_for_bench};

// Verbatim from ../shared/mavlink-server/README.md (what mavlink-server published).
const ATTITUDE_JSON: &str = r#"{"header":{"system_id":1,"component_id":1,"sequence":102,"message_id":30},"message":{"type":"ATTITUDE","time_boot_ms":1801,"roll":-0.000028066039,"pitch":-0.00007939384,"yaw":0.00000095156014,"rollspeed":0.000025029156,"pitchspeed":0.000044178152,"yawspeed":0.00006253037}}"#;
const HEARTBEAT_JSON: &str = r#"{"header":{"system_id":1,"component_id":1,"sequence":0,"message_id":0},"message":{"type":"HEARTBEAT","custom_mode":19,"mavtype":{"type":"MAV_TYPE_SUBMARINE"},"autopilot":{"type":"MAV_AUTOPILOT_ARDUPILOTMEGA"},"base_mode":"MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED","system_status":{"type":"MAV_STATE_ACTIVE"},"mavlink_version":3}}"#;

/// MAVLink 2 ATTITUDE (id 30) from 1/1, sequence 102, with the JSON's values: header, 28-byte
/// payload, CRC computed with ATTITUDE's CRC extra 39.
fn attitude_frame() -> Vec<u8> {
    let mut payload = Vec::new();
    payload.extend(1801u32.to_le_bytes());
    for x in [
        -0.000_028_066_039f32,
        -0.000_079_393_84,
        0.000_000_951_560_14,
        0.000_025_029_156,
        0.000_044_178_152,
        0.000_062_530_37,
    ] {
        payload.extend(x.to_le_bytes());
    }
    while payload.last() == Some(&0) {
        payload.pop(); // MAVLink 2 trims trailing zeros
    }
    let mut f = vec![0xFD, payload.len() as u8, 0, 0, 102, 1, 1, 30, 0, 0];
    f.extend(&payload);
    let mut crc: u16 = 0xFFFF;
    for &b in f[1..].iter().chain(std::iter::once(&39u8)) {
        let mut t = b ^ (crc as u8);
        t ^= t << 4;
        crc = (crc >> 8) ^ (u16::from(t) << 8) ^ (u16::from(t) << 3) ^ (u16::from(t) >> 4);
    }
    f.extend(crc.to_le_bytes());
    f
}

fn benches(c: &mut Criterion) {
    let frame = attitude_frame();
    assert_eq!(read_frames_for_bench(&frame), 1, "the frame reads");
    assert_eq!(read_json_for_bench(ATTITUDE_JSON.as_bytes()), Ok(30));
    c.bench_function("blueos/json_attitude", |b| {
        b.iter(|| read_json_for_bench(black_box(ATTITUDE_JSON.as_bytes())))
    });
    c.bench_function("blueos/json_heartbeat", |b| {
        b.iter(|| read_json_for_bench(black_box(HEARTBEAT_JSON.as_bytes())))
    });
    c.bench_function("blueos/raw_attitude", |b| {
        b.iter(|| read_frames_for_bench(black_box(&frame)))
    });
}

criterion_group!(group, benches);
criterion_main!(group);
