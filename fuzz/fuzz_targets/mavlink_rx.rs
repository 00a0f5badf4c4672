//! The vehicle's and the ground station's MAVLink receive path: any bytes, as one datagram and
//! as a byte stream split in two, with and without a signing key. It must never panic.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = tether_transport::mavlink::parse_for_fuzzing(data);
});
