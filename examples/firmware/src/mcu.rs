//! What only the microcontroller has: SysTick as the counter around a tick, the stack's
//! high-water mark by paint and scan, and the replay of recorded ticks over semihosting.
//!
//! Under QEMU with `-icount shift=S` every guest instruction advances the virtual clock by
//! exactly 2^S ns, and SysTick on the core clock (25 MHz on the MPS2: 40 ns a count) counts
//! that clock, so a SysTick interval of `c` counts is `c · 40 / 2^S` instructions
//! (`README.md`, "On a microcontroller": the method and its calibration).

use core::ffi::CStr;

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use semihosting::fs::File;
use semihosting::io::Read as _;

use crate::law::{Control, Law, Measurement, Reference};
use crate::wire::{self, CommandLine, HEADER_LEN, RECORD_LEN};
use crate::{Error, NF, NR};

/// SysTick's counter is 24 bits wide.
const SYST_MASK: u32 = 0x00ff_ffff;

/// SysTick counting down from 2^24 − 1 on the core clock, free-running, no interrupt.
pub struct Timer {
    _syst: SYST,
}

impl Timer {
    pub fn start(mut syst: SYST) -> Timer {
        syst.disable_interrupt();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(SYST_MASK);
        syst.clear_current();
        syst.enable_counter();
        Timer { _syst: syst }
    }

    /// The counter now.
    #[inline(always)]
    pub fn now(&self) -> u32 {
        SYST::get_current()
    }

    /// Counts from `start` to `end` (one wrap at most: 2^24 counts, 5.2 million
    /// instructions at `shift=7`).
    pub fn elapsed(start: u32, end: u32) -> u32 {
        start.wrapping_sub(end) & SYST_MASK
    }

    /// Counts taken by `f` (its inputs and its result pass through `black_box`, so that the
    /// compiler keeps the work between the two reads of the counter).
    #[inline(always)]
    pub fn measure<T, R>(&self, input: &mut T, f: impl FnOnce(&mut T) -> R) -> (R, u32) {
        let t0 = self.now();
        let input = core::hint::black_box(input);
        let r = core::hint::black_box(f(input));
        let t1 = self.now();
        (r, Timer::elapsed(t0, t1))
    }
}

/// The stack's high-water mark: paint the free stack below the caller with a pattern, let
/// the code run, then find the lowest word it changed.
#[allow(unsafe_code)]
pub mod stack {
    use core::ptr::{read_volatile, write_volatile};

    /// The pattern (cortex-m-rt's `STACK_PAINT_VALUE`).
    pub const PAINT: u32 = 0xcccc_cccc;
    /// Words left unpainted below the painter's own stack pointer.
    const MARGIN: usize = 16;
    /// Bytes painted at most below the painter (the emulator's RAM is 4 MiB; a tick uses a
    /// few KiB): a result of `DEPTH` or more means the tick went deeper than the paint.
    pub const DEPTH: usize = 64 * 1024;

    extern "C" {
        /// cortex-m-rt's linker script: the lowest address of the stack (the end of
        /// `.bss` and `.uninit`); the stack grows down from `_stack_start` to here.
        static _stack_end: u32;
        /// The initial stack pointer (the top of RAM).
        static _stack_start: u32;
    }

    /// Bytes of stack in use now (from the initial stack pointer down to here).
    #[inline(always)]
    pub fn depth() -> usize {
        (core::ptr::addr_of!(_stack_start) as usize).saturating_sub(pointer())
    }

    fn bottom() -> usize {
        // Only the address of the linker symbol, never its value.
        core::ptr::addr_of!(_stack_end) as usize
    }

    /// The stack pointer now.
    #[inline(always)]
    pub fn pointer() -> usize {
        cortex_m::register::msp::read() as usize
    }

    /// The lowest address painted: `DEPTH` below the stack pointer, or the stack's bottom.
    fn floor(sp: usize) -> usize {
        bottom().max(sp.saturating_sub(DEPTH))
    }

    /// Paint every word from `floor` to just below this function's frame.
    #[inline(never)]
    fn paint(floor: usize) {
        let top = pointer() - 4 * MARGIN;
        let mut a = floor;
        while a < top {
            // SAFETY: `a` is word-aligned (cortex-m-rt aligns `_stack_end` to 4) and lies
            // between the bottom of the stack region and below this function's frame: stack
            // memory no live frame uses (no interrupt is enabled, the program is one thread).
            unsafe { write_volatile(a as *mut u32, PAINT) };
            a += 4;
        }
    }

    /// The lowest address whose word is no longer the paint (the top of the painted region
    /// when nothing below it was touched).
    #[inline(never)]
    fn lowest_touched(floor: usize) -> usize {
        let top = pointer();
        let mut a = floor;
        while a < top {
            // SAFETY: as in `paint`: aligned, inside the stack region, below this frame.
            if unsafe { read_volatile(a as *const u32) } != PAINT {
                break;
            }
            a += 4;
        }
        a
    }

    /// `f`'s result, and the bytes of stack below the caller's stack pointer it used (its
    /// high-water mark; [`DEPTH`] or more: deeper than the paint).
    #[inline(always)]
    pub fn used_below<R>(f: impl FnOnce() -> R) -> (R, usize) {
        let sp = pointer();
        let floor = floor(sp);
        paint(floor);
        let r = core::hint::black_box(f());
        (r, sp.saturating_sub(lowest_touched(floor)))
    }
}

/// Why a firmware binary stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Failure {
    Run(Error),
    Usage(&'static str),
    /// A semihosting call failed (a file that does not open, a read that fails).
    Io,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Run(e)
    }
}

impl From<semihosting::io::Error> for Failure {
    fn from(_: semihosting::io::Error) -> Self {
        Failure::Io
    }
}

/// Ends the program over semihosting: status 0, or 1 after printing the failure (without
/// its values, so that no float formatting is linked).
pub fn exit(result: Result<(), Failure>) -> ! {
    let code = match result {
        Ok(()) => 0,
        Err(f) => {
            match f {
                Failure::Run(e) => match e.tick() {
                    Some(k) => semihosting::eprintln!("error: tick {k}: {}", e.what()),
                    None => semihosting::eprintln!("error: {}", e.what()),
                },
                Failure::Usage(u) => semihosting::eprintln!("error: {u}"),
                Failure::Io => semihosting::eprintln!("error: a semihosting call failed"),
            }
            1
        }
    };
    semihosting::process::exit(code)
}

/// `cortex_m::asm::delay(CALIBRATION_DELAY)` runs `CALIBRATION_DELAY + 1` turns of a
/// two-instruction loop (`subs`, `bne`): a known number of instructions to calibrate the
/// counts against.
pub const CALIBRATION_DELAY: u32 = 100_000;

/// Starts SysTick and prints `calibration <counts of an empty interval> <counts of
/// delay(CALIBRATION_DELAY)> <CALIBRATION_DELAY>`, and `size control <bytes>`: the
/// controller's state (settings, integrators, the model and its parameters, workspace).
pub fn start_timer() -> Result<Timer, Failure> {
    let p = cortex_m::Peripherals::take().ok_or(Failure::Usage("the peripherals are taken"))?;
    let timer = Timer::start(p.SYST);
    let ((), empty) = timer.measure(&mut (), |_| ());
    let ((), delay) = timer.measure(&mut (), |_| cortex_m::asm::delay(CALIBRATION_DELAY));
    semihosting::println!("calibration {empty} {delay} {CALIBRATION_DELAY}");
    semihosting::println!("size control {}", core::mem::size_of::<Control>());
    Ok(timer)
}

/// The semihosting arguments after the program's name: the replay directory, then each law
/// named, passed to `f`.
pub fn for_each_law(mut f: impl FnMut(&str, Law) -> Result<(), Failure>) -> Result<(), Failure> {
    let args = semihosting::experimental::env::args::<256>()?;
    let mut args = (&args).skip(1);
    let bad = Failure::Usage("an argument is not UTF-8");
    let dir = args
        .next()
        .ok_or(Failure::Usage("usage: DIR LAW... (LAW: paper or full)"))?
        .map_err(|_| bad)?;
    for name in args {
        let law = Law::from_name(name.map_err(|_| bad)?)
            .ok_or(Failure::Usage("a law is paper or full"))?;
        f(dir, law)?;
    }
    Ok(())
}

/// `DIR/<law>.bin` as a C string in `buf`.
fn replay_path<'a>(buf: &'a mut [u8; 256], dir: &str, law: Law) -> Result<&'a CStr, Failure> {
    let parts = [dir.as_bytes(), b"/", law.name().as_bytes(), b".bin\0"];
    let mut n = 0;
    for p in parts {
        let end = n + p.len();
        buf.get_mut(n..end)
            .ok_or(Failure::Usage("the replay directory's path is too long"))?
            .copy_from_slice(p);
        n = end;
    }
    CStr::from_bytes_with_nul(&buf[..n]).map_err(|_| Failure::Usage("a NUL in the path"))
}

/// Fills `buf` from `file`; false at the end of the file (before the first byte).
fn read_exact(file: &mut File, buf: &mut [u8]) -> Result<bool, Failure> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..])? {
            0 if n == 0 => return Ok(false),
            0 => return Err(Failure::Run(Error::Record)),
            m => n += m,
        }
    }
    Ok(true)
}

/// Replays `DIR/<law>.bin` (`closed-loop --record DIR` on the host) through `tick`: makes the
/// controller (`new`, here so that its only copy is in this frame), sets it to the header's
/// start, then per record runs one tick and prints its command
/// line and `cost <law> <k> <SysTick counts> <stack bytes below the caller>`; at the end
/// `stack <law> <bytes in use at the tick's call> <most below it in a tick> <most below it in
/// the replay's reading and printing>` (the three give the program's stack high-water mark).
pub fn replay(
    timer: &Timer,
    dir: &str,
    law: Law,
    new: impl FnOnce() -> Result<Control, Error>,
    mut tick: impl FnMut(
        &mut Control,
        usize,
        &Measurement<NR, NF>,
        &Reference<NR>,
    ) -> Result<[f64; NR], Error>,
) -> Result<(), Failure> {
    let mut path = [0u8; 256];
    let mut file = File::open(replay_path(&mut path, dir, law)?).map_err(|_| {
        Failure::Usage(
            "cannot open DIR/<law>.bin (`closed-loop --record DIR` on the host writes it)",
        )
    })?;
    let mut header = [0u8; HEADER_LEN];
    if !read_exact(&mut file, &mut header)? {
        return Err(Failure::Run(Error::Record));
    }
    let hold = wire::decode_header(&header);
    let mut control = new()?;
    control.hold_at(&hold.theta, &hold.e, &hold.v_hold)?;
    control.begin_motion();
    let mut record = [0u8; RECORD_LEN];
    let mut k = 0;
    let (mut depth, mut tick_most, mut io_most) = (0, 0, 0);
    loop {
        let (more, io) = stack::used_below(|| read_exact(&mut file, &mut record));
        io_most = io.max(io_most);
        if !more? {
            break;
        }
        let (m, r) = wire::decode(&record);
        depth = stack::depth().max(depth);
        let ((command, counts), used) =
            stack::used_below(|| timer.measure(&mut control, |c| tick(c, k, &m, &r)));
        tick_most = used.max(tick_most);
        let command = command?;
        let ((), io) = stack::used_below(|| {
            semihosting::println!(
                "{}",
                CommandLine {
                    law,
                    k,
                    command: &command
                }
            );
            semihosting::println!("cost {} {k} {counts} {used}", law.name());
        });
        io_most = io.max(io_most);
        k += 1;
    }
    semihosting::println!("stack {} {depth} {tick_most} {io_most}", law.name());
    Ok(())
}

/// The `controller` and `paper-tick` binaries: start SysTick, then replay each law the
/// arguments name. `GENERATED_ONLY` (a constant, so that the other branch is not linked): the
/// paper's law alone through [`Control::tick_generated`]; else either law through
/// [`Control::tick`].
pub fn replay_main<const GENERATED_ONLY: bool>() -> ! {
    exit((|| {
        let timer = start_timer()?;
        for_each_law(|dir, law| {
            if !GENERATED_ONLY {
                let new = || Control::new(law);
                return replay(&timer, dir, law, new, |c, k, m, r| c.tick(k, m, r));
            }
            if law != Law::Paper {
                return Err(Failure::Usage("this binary has the paper's law only"));
            }
            let new = || Control::new(Law::Paper);
            replay(&timer, dir, law, new, |c, k, m, r| {
                c.tick_generated(k, m, r)
            })
        })
    })())
}
