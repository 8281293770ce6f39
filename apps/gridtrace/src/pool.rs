//! The worker threads of `render` and `trace`: a rayon pool of the size
//! `--threads` asks for.

use anyhow::{Context, Result};

/// Runs `f` on a rayon pool of `threads` worker threads (default: all
/// cores), passing it the thread count.
pub fn in_pool(threads: Option<usize>, f: impl FnOnce(usize) -> Result<()> + Send) -> Result<()> {
    let threads = threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting the worker threads")?;
    pool.install(|| f(threads))
}
