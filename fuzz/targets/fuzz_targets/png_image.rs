#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| inhand_fuzz::png_image(data));
