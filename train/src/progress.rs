//! Progress bars that stay quiet when asked to (`SAFEFUSION_PROGRESS=off`, or not a terminal).

use indicatif::{ProgressBar, ProgressStyle};

pub fn bar(enabled: bool, length: u64, message: &str) -> ProgressBar {
    let quiet = std::env::var("SAFEFUSION_PROGRESS").is_ok_and(|v| v == "off");
    if !enabled || quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(length);
    bar.set_style(
        ProgressStyle::with_template("{msg:28} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_message(message.to_string());
    bar
}
