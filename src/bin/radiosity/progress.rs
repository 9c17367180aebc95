//! The stderr progress bar of `solve` and `bake` (hidden with `--quiet`).

/// The stderr progress bar of `solve` and `bake` (hidden with `--quiet`): 1000 steps, see
/// [`solve_position`].
pub fn progress_bar(quiet: bool) -> indicatif::ProgressBar {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(1000)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix:>9} [{bar:30}] {msg} ETA {eta}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}

/// Progress on a log scale from 1 (nothing shot) to the convergence threshold, in 1000 steps.
pub fn solve_position(unshot_fraction: f64, convergence: f64) -> u64 {
    let done = (unshot_fraction.max(convergence).ln() / convergence.ln()).clamp(0.0, 1.0);
    (done * 1000.0) as u64
}
