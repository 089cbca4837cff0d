//! Make stack overflows visible to libFuzzer without AddressSanitizer.
//!
//! Under libFuzzer, `main` is libFuzzer's, so Rust's own stack-overflow handler (with its
//! alternate signal stack) is never installed, and libFuzzer's SIGSEGV handler runs on the
//! overflowed stack: the process dies silently, with no crash artifact. This installs,
//! before libFuzzer sets its handlers (it keeps an existing SA_SIGINFO handler), a SIGSEGV /
//! SIGBUS handler on a 1 MiB alternate stack that reports the signal and aborts: libFuzzer's
//! SIGABRT handler then reports a deadly signal and saves the input as a crash artifact.

pub fn install() {
    const ALT: usize = 1 << 20;
    unsafe {
        let stack = libc::mmap(
            std::ptr::null_mut(),
            ALT,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
            -1,
            0,
        );
        assert!(stack != libc::MAP_FAILED);
        let ss = libc::stack_t {
            ss_sp: stack,
            ss_flags: 0,
            ss_size: ALT,
        };
        assert_eq!(libc::sigaltstack(&ss, std::ptr::null_mut()), 0);
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = handler as *const () as usize;
        sa.sa_flags = libc::SA_SIGINFO | libc::SA_ONSTACK;
        libc::sigemptyset(&mut sa.sa_mask);
        for sig in [libc::SIGSEGV, libc::SIGBUS] {
            assert_eq!(libc::sigaction(sig, &sa, std::ptr::null_mut()), 0);
        }
    }
}

extern "C" fn handler(sig: libc::c_int, _: *mut libc::siginfo_t, _: *mut libc::c_void) {
    let msg: &[u8] = if sig == libc::SIGSEGV {
        b"\n==flebot-fuzz== SIGSEGV (stack overflow, most likely): aborting\n"
    } else {
        b"\n==flebot-fuzz== SIGBUS: aborting\n"
    };
    unsafe {
        libc::write(2, msg.as_ptr().cast(), msg.len());
        libc::abort();
    }
}
