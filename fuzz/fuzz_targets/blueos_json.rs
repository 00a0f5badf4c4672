//! The BlueOS link's JSON receive path (what mavlink-server publishes on `mavlink/out`): any
//! bytes are read or refused with a named fault, a message that reads writes back to itself,
//! and nothing panics.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = tether_transport::mavlink::decode_json_for_fuzzing(data);
});
