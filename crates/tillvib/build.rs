//! Tells the tests which SIMD levels the machine that builds them has, so that a test
//! of a level the CPU lacks is reported as ignored rather than passed (Rust's test
//! harness has no skip at run time): `cfg(tillvib_cpu_has_avx2)` and
//! `cfg(tillvib_cpu_has_avx512)`, used as
//! `#[cfg_attr(not(tillvib_cpu_has_avx512), ignore = "this CPU has no AVX-512")]`.
//!
//! The features are those the kernels of `src/dispatch.rs` are compiled with. Nothing
//! is emitted when cross-compiling (the build machine says nothing about the target).
//! `TILLVIB_TEST_CPU=baseline|avx2|avx512` overrides the detection, to check the
//! other configuration compiles (`cargo test` then lists the tests of the levels above
//! it as ignored, and fails the ones below it claims but the CPU lacks).

fn main() {
    println!("cargo::rustc-check-cfg=cfg(tillvib_cpu_has_avx2)");
    println!("cargo::rustc-check-cfg=cfg(tillvib_cpu_has_avx512)");
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=TILLVIB_TEST_CPU");
    let (avx2, avx512) = match std::env::var("TILLVIB_TEST_CPU").as_deref() {
        Ok("baseline") => (false, false),
        Ok("avx2") => (true, false),
        Ok("avx512") => (true, true),
        _ => detected(),
    };
    if avx2 {
        println!("cargo::rustc-cfg=tillvib_cpu_has_avx2");
    }
    if avx512 {
        println!("cargo::rustc-cfg=tillvib_cpu_has_avx512");
    }
}

/// (AVX2 and FMA, AVX-512 F/DQ/VL) on the build machine, if it is the target.
fn detected() -> (bool, bool) {
    let native = std::env::var("HOST").ok() == std::env::var("TARGET").ok();
    #[cfg(target_arch = "x86_64")]
    if native && std::env::var("CARGO_CFG_TARGET_ARCH").as_deref() == Ok("x86_64") {
        use std::arch::is_x86_feature_detected as has;
        let avx2 = has!("avx2") && has!("fma");
        let avx512 = avx2 && has!("avx512f") && has!("avx512dq") && has!("avx512vl");
        return (avx2, avx512);
    }
    let _ = native;
    (false, false)
}
