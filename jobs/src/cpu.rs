//! The start-up check that this CPU runs what the build was compiled for.
//!
//! The workspace builds for x86-64-v3 (`.cargo/config.toml`). Run on a CPU without one of its
//! features, the first vector instruction would kill the process with SIGILL and no word of
//! why; this check says which feature is missing and how to build for the CPU instead. It
//! reads the features the compiler was told to use (`cfg!(target_feature)`), so a portable
//! build (`RUSTFLAGS="-C target-cpu=x86-64"`) checks nothing.

/// Exits with status 2 and a message on standard error when the CPU lacks a feature the
/// build uses. Called first thing in `main`, before any work that could use them.
pub fn require_build_features() {
    #[cfg(target_arch = "x86_64")]
    {
        let missing = missing_features();
        if !missing.is_empty() {
            eprintln!(
                "error: this collisiongen was built for CPU features this machine lacks ({}).\n\
                 The workspace builds for x86-64-v3 (.cargo/config.toml); rebuild for any x86-64 with\n\
                 \n    RUSTFLAGS=\"-C target-cpu=x86-64\" cargo build --release\n\
                 \n(the same results, about 5 % slower).",
                missing.join(", ")
            );
            std::process::exit(2);
        }
    }
}

/// The x86-64-v3 features the build was compiled with that this CPU does not report.
#[cfg(target_arch = "x86_64")]
fn missing_features() -> Vec<&'static str> {
    macro_rules! check {
        ($($feature:tt),*) => {{
            let mut missing = Vec::new();
            $(
                if cfg!(target_feature = $feature) && !std::arch::is_x86_feature_detected!($feature) {
                    missing.push($feature);
                }
            )*
            missing
        }};
    }
    check!("avx", "avx2", "fma", "bmi1", "bmi2", "f16c", "lzcnt", "movbe")
}
