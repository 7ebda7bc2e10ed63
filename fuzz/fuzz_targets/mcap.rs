//! libFuzzer target `mcap`: the `mcap` target of `wip-fuzz` on libFuzzer's inputs.
#![no_main]

use libfuzzer_sys::fuzz_target;

thread_local! {
    static TARGET: wip_fuzz::BytesInput = wip_fuzz::BytesInput::new("mcap");
}

fuzz_target!(|data: &[u8]| {
    TARGET.with(|t| {
        t.run(data);
    });
});
