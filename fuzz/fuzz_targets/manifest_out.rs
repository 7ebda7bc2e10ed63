//! libFuzzer target `manifest_out`: the `manifest_out` target of `wip-fuzz` on libFuzzer's inputs.
#![no_main]

use libfuzzer_sys::fuzz_target;

thread_local! {
    static TARGET: wip_fuzz::BytesInput = wip_fuzz::BytesInput::new("manifest_out");
}

fuzz_target!(|data: &[u8]| {
    TARGET.with(|t| {
        t.run(data);
    });
});
