#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| inhand_fuzz::ethercat_frame(data));
