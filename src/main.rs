//! The `excaval` binary: parses its command line and calls the library
//! (`src/cli/`, one file per command).

mod cli;

/// mimalloc instead of glibc's malloc. Why: under load the tick threads
/// allocate messages that the I/O threads free; with glibc those frees take
/// the tick thread's arena lock, so a preempted low-priority I/O thread can
/// stall a tick (priority inversion). mimalloc frees across threads without
/// a lock, and is faster besides.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> anyhow::Result<()> {
    cli::run()
}
