#![no_main]

#[path = "../harness_urdf.rs"]
mod harness_urdf;
#[path = "../stack_overflow.rs"]
mod stack_overflow;

libfuzzer_sys::fuzz_target!(init: stack_overflow::install(), |data: &[u8]| harness_urdf::urdf_import(data));
