//! sgreg-core as firmware.
//!
//! On `thumbv7em-none-eabihf` this is a bare-metal Cortex-M4F image (cortex-m-rt, no heap, no
//! global allocator: it would not link if the core needed `alloc`) that registers the sample
//! office and reports over semihosting. On the host the same run prints the same summary, so
//! the two can be compared bit for bit.
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]
#![forbid(unsafe_code)]

mod scenario;

#[cfg(target_os = "none")]
mod firmware {
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hprintln};
    use panic_halt as _;
    use sgreg_core::coarse::CoarseWorkspace;

    #[entry]
    fn main() -> ! {
        let mut workspace = CoarseWorkspace::new();
        match super::scenario::run(&mut workspace) {
            Ok(s) => {
                hprintln!("matches {} inliers {}", s.matches, s.inliers);
                hprintln!("yaw_rad {} t_m {:?}", s.yaw_rad, s.translation_m);
                hprintln!("pose_bits {:08x?}", s.pose_bits);
                hprintln!("feature_hash {:08x}", s.feature_hash);
                debug::exit(debug::EXIT_SUCCESS);
            }
            Err(e) => {
                hprintln!("error: {}", e);
                debug::exit(debug::EXIT_FAILURE);
            }
        }
        loop {
            cortex_m::asm::wfi();
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() -> std::process::ExitCode {
    let mut workspace = Box::new(sgreg_core::coarse::CoarseWorkspace::new());
    match scenario::run(&mut workspace) {
        Ok(s) => {
            println!("matches {} inliers {}", s.matches, s.inliers);
            println!("yaw_rad {} t_m {:?}", s.yaw_rad, s.translation_m);
            println!("pose_bits {:08x?}", s.pose_bits);
            println!("feature_hash {:08x}", s.feature_hash);
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
