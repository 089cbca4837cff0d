#![no_main]

#[path = "../harness.rs"]
mod harness;
#[path = "../stack_overflow.rs"]
mod stack_overflow;

libfuzzer_sys::fuzz_target!(init: stack_overflow::install(), |data: &[u8]| harness::pipeline(data));
