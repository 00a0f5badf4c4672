//! BlueOS's camera samples (`foxglove.CompressedVideo`, CDR): any bytes are read or refused
//! with a named error, and a sample that reads writes back to the same message.
#![no_main]

use tether_video::compressed::CompressedVideo;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(m) = CompressedVideo::decode(data) {
        assert_eq!(CompressedVideo::decode(&m.encode()), Ok(m));
    }
});
