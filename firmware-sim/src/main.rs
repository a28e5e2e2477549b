//! sgreg-core as firmware.
//!
//! On `thumbv7em-none-eabihf` this is a bare-metal Cortex-M4F image (cortex-m-rt, no heap, no
//! global allocator: it would not link if the core needed `alloc`) that registers its own
//! scene graph against a received coarse message, for each of the [`scenario`] scenes, and
//! logs with `defmt` over semihosting (`defmt-semihosting`; `defmt-print` decodes the frames
//! with the ELF's interned strings): the result, the SysTick ticks of each stage (under
//! `qemu -icount shift=0` they advance with executed instructions; a delay loop of known length
//! calibrates them) and the peak stack.
//!
//! On the host the binary is the runner: `sgreg-firmware-sim` prints the same result lines
//! from the same core, and `sgreg-firmware-sim report` builds the firmware, runs it in QEMU,
//! decodes its log with `defmt-print` and prints the JSON report (see `--help`).
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]
// The core forbids unsafe code; the firmware needs it once, to read the painted stack.
#![deny(unsafe_code)]

mod scenario;

#[cfg(target_os = "none")]
mod firmware {
    use core::fmt::Write;
    use core::sync::atomic::{AtomicU32, Ordering};

    use cortex_m::peripheral::SYST;
    use cortex_m::peripheral::syst::SystClkSource;
    use cortex_m_rt::{entry, exception};
    use cortex_m_semihosting::debug;
    use defmt_semihosting as _;
    use panic_halt as _;
    use sgreg_core::coarse::RemoteWorkspace;
    use sgreg_core::message::RemoteMap;

    use crate::scenario::{MATCHES, NODES, SCENES, Stage, run, write_summary};

    /// SysTick reload: the full 24 bits.
    const RELOAD: u32 = 0x00FF_FFFF;
    /// Iterations of the calibration loop (`subs; bne`: 2 instructions each, plus 2).
    const CALIBRATION_LOOPS: u32 = 1_000_000;

    /// SysTick wraps so far (each is `RELOAD + 1` ticks).
    static WRAPS: AtomicU32 = AtomicU32::new(0);

    #[exception]
    fn SysTick() {
        WRAPS.fetch_add(1, Ordering::Relaxed);
    }

    /// Ticks since the clock started (wraps counted by the SysTick exception).
    fn ticks() -> u64 {
        loop {
            let wraps = WRAPS.load(Ordering::Relaxed);
            let current = SYST::get_current();
            if WRAPS.load(Ordering::Relaxed) == wraps {
                return u64::from(wraps) * u64::from(RELOAD + 1) + u64::from(RELOAD - current);
            }
        }
    }

    /// Bytes of stack ever used: cortex-m-rt paints the stack (`paint-stack`) before `main`;
    /// the lowest word no longer painted marks the deepest the stack reached.
    #[allow(unsafe_code)]
    fn peak_stack_bytes() -> usize {
        unsafe extern "C" {
            static _stack_end: u32;
            static _stack_start: u32;
        }
        let low = core::ptr::addr_of!(_stack_end) as usize;
        let high = core::ptr::addr_of!(_stack_start) as usize;
        let mut address = low;
        while address < high {
            // SAFETY: every word in [_stack_end, _stack_start) is RAM the linker reserved for
            // the stack; reading it has no side effect.
            let word = unsafe { core::ptr::read_volatile(address as *const u32) };
            if word != cortex_m_rt::STACK_PAINT_VALUE {
                break;
            }
            address += 4;
        }
        high - address
    }

    #[entry]
    fn main() -> ! {
        // Placed in .bss by the linker (cortex-m-rt hands `static mut` here out as `&'static
        // mut`), so they count as static RAM and never sit on the stack.
        static mut WORKSPACE: RemoteWorkspace<NODES, MATCHES> = RemoteWorkspace::new();
        static mut REMOTE: RemoteMap<NODES> = RemoteMap::new([0; 2], None);

        let code = report(WORKSPACE, REMOTE);
        debug::exit(code);
        loop {
            cortex_m::asm::wfi();
        }
    }

    fn report(
        workspace: &mut RemoteWorkspace<NODES, MATCHES>,
        remote: &mut RemoteMap<NODES>,
    ) -> debug::ExitStatus {
        let Some(peripherals) = cortex_m::Peripherals::take() else {
            return debug::EXIT_FAILURE;
        };
        let mut syst = peripherals.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        // The first reload (from the cleared 0 to RELOAD) is not a wrap: start after it.
        while SYST::get_current() == 0 {}

        let start = ticks();
        cortex_m::asm::delay(CALIBRATION_LOOPS);
        let calibration = ticks() - start;
        let loop_instructions = 2 * u64::from(CALIBRATION_LOOPS) + 2;
        defmt::println!("calibration {=u64} {=u64}", calibration, loop_instructions);

        let mut status = debug::EXIT_SUCCESS;
        for scene in &SCENES {
            defmt::println!("scene {=str}", scene.name);
            let mut stage_ticks = [0u64; Stage::ALL.len()];
            let mut last = ticks();
            let result = run(scene, workspace, remote, |stage| {
                let now = ticks();
                if let Some(slot) = Stage::ALL.iter().position(|&s| s == stage) {
                    stage_ticks[slot] = now - last;
                }
                last = now;
            });
            for (stage, t) in Stage::ALL.iter().zip(stage_ticks) {
                defmt::println!("stage {=str} {=u64}", stage.name(), t);
            }
            // The result lines are text shared with the host build (compared bit for bit), so
            // they cross as strings; everything else is a defmt format with its arguments.
            let mut text = heapless::String::<512>::new();
            match result {
                Ok(summary) => {
                    let _ = write_summary(&mut text, &summary);
                    for line in text.lines() {
                        defmt::println!("{=str}", line);
                    }
                }
                Err(e) => {
                    let _ = write!(text, "{e}");
                    defmt::println!("error: {=str}", text.as_str());
                    status = debug::EXIT_FAILURE;
                }
            }
        }
        defmt::println!("stack {=usize}", peak_stack_bytes());
        status
    }
}

#[cfg(not(target_os = "none"))]
mod link;
#[cfg(not(target_os = "none"))]
mod runner;

#[cfg(not(target_os = "none"))]
fn main() -> std::process::ExitCode {
    runner::main()
}
