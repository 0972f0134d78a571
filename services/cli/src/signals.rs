//! SIGINT and SIGTERM as a flag, for loops that do not sleep on an iceoryx2 WaitSet (which
//! reports them itself): the remote consumers.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// A flag set once SIGINT or SIGTERM arrives.
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for s in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(s, flag.clone())?;
    }
    Ok(flag)
}
