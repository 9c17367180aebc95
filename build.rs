//! Compiles xatlas's C++ (vendor/xatlas, for the `baker` feature) single-threaded.
//!
//! xatlas's own task scheduler can lose a wake-up when an atlas is destroyed (`xatlas::Destroy`
//! was seen to wait for ever in `Scheduler::stop()`), so it is built with `XA_MULTITHREADED=0`
//! here, in the crate's own build script, where every crate that depends on this one gets it too:
//! a `.cargo/config.toml` would apply only to builds started inside this repository. Without the
//! scheduler xatlas keeps no mutable global state, so separate atlases run in parallel on rayon's
//! threads instead (`bake::unwrap`).

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-changed=vendor/xatlas/xatlas.cpp");
    println!("cargo::rerun-if-changed=vendor/xatlas/xatlas.h");
    // The `cc` build dependency comes with the `baker` feature only: a game's runtime-only build
    // compiles no C++.
    #[cfg(feature = "baker")]
    compile_xatlas();
}

#[cfg(feature = "baker")]
fn compile_xatlas() {
    let target = std::env::var("TARGET").unwrap_or_default();
    let mut build = cc::Build::new();
    build
        .cpp(true)
        .file("vendor/xatlas/xatlas.cpp")
        .include("vendor/xatlas")
        .define("XA_MULTITHREADED", "0")
        .define("NDEBUG", None)
        .flag_if_supported("-std=c++11")
        .flag_if_supported("-Wno-missing-field-initializers")
        .flag_if_supported("-Wno-sign-compare")
        .flag_if_supported("-Wno-deprecated")
        .flag_if_supported("-Wno-unused-parameter")
        // Unwrapping is a bake phase: optimised even in debug builds of this crate.
        .opt_level(3)
        .debug(false)
        .warnings(false);
    if target.contains("apple") {
        build.cpp_link_stdlib("c++").cpp_set_stdlib("c++");
    }
    build.compile("xatlas");
}
