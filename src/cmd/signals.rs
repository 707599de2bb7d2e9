//! The signals that stop a long-running command: Ctrl-C (SIGINT) and, on Unix, SIGTERM (systemd,
//! `kill`) and SIGHUP (a dropped SSH session), handled alike so every command releases the helm,
//! flushes and closes its files on any of them. SIGXFSZ (a file over `ulimit -f`) is ignored,
//! so the write fails with its error and the command stops as on any failed write, saying so.

/// Ignores SIGXFSZ for the process: an oversized write then fails with EFBIG instead of killing
/// the process silently (exit 153) with its lock left and the helm not released.
pub fn ignore_file_size_signal() {
    #[cfg(unix)]
    {
        use nix::sys::signal::{signal, SigHandler, Signal};
        // SAFETY: SIG_IGN runs no handler code; it is set once, before any other thread starts.
        if let Err(e) = unsafe { signal(Signal::SIGXFSZ, SigHandler::SigIgn) } {
            eprintln!(
                "warning: cannot ignore SIGXFSZ ({e}): a file over ulimit -f kills the process"
            );
        }
    }
}

/// Resolves at the first Ctrl-C, SIGTERM or SIGHUP.
pub async fn interrupted() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match (
            signal(SignalKind::terminate()),
            signal(SignalKind::hangup()),
        ) {
            (Ok(mut term), Ok(mut hup)) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                    _ = hup.recv() => {}
                }
            }
            (term, hup) => {
                let e = term.err().or(hup.err()).map(|e| e.to_string());
                tracing::warn!(error = ?e, "cannot listen for SIGTERM and SIGHUP");
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
