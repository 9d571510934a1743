//! Operator interrupts of a flight: SIGINT, SIGTERM and SIGHUP (what Ctrl-C, `kill`, systemd
//! and Docker, and a closed terminal send) all ask for the same thing, an abort.
//!
//! [`Interrupts`] delivers them one by one; the executor decides what each means (the first
//! aborts, the second hurries the abort, the third sends everyone RTL: `crate::exec::run`).
//! Registering the handlers replaces the default action (immediate exit) for the whole
//! process, so a flight is never left to PX4's failsafes by a plain `kill`.
use tokio::sync::mpsc;

/// A stream of interrupt requests, each named by its cause (e.g. "SIGTERM").
pub struct Interrupts {
    /// `None`: nothing ever interrupts.
    requests: Option<mpsc::UnboundedReceiver<&'static str>>,
}

impl Interrupts {
    /// Never interrupted.
    pub fn none() -> Interrupts {
        Interrupts { requests: None }
    }

    /// SIGINT, SIGTERM and SIGHUP of this process, from now on. Must be called inside a tokio
    /// runtime (the handlers are the runtime's).
    pub fn unix_signals() -> std::io::Result<Interrupts> {
        use tokio::signal::unix::{signal, SignalKind};
        let mut int = signal(SignalKind::interrupt())?;
        let mut term = signal(SignalKind::terminate())?;
        let mut hup = signal(SignalKind::hangup())?;
        let (tx, rx) = mpsc::unbounded_channel();
        tokio::spawn(async move {
            loop {
                let name = tokio::select! {
                    _ = int.recv() => "SIGINT",
                    _ = term.recv() => "SIGTERM",
                    _ = hup.recv() => "SIGHUP",
                };
                if tx.send(name).is_err() {
                    return; // nobody listens any more
                }
            }
        });
        Ok(Interrupts { requests: Some(rx) })
    }

    /// Interrupts that the caller sends itself, each named by its cause (an embedding
    /// program's abort button, a test's abort at a chosen moment).
    pub fn channel() -> (mpsc::UnboundedSender<&'static str>, Interrupts) {
        let (tx, rx) = mpsc::unbounded_channel();
        (tx, Interrupts { requests: Some(rx) })
    }

    /// Resolves with the next interrupt's cause; never, if there is none to come.
    pub async fn next(&mut self) -> &'static str {
        match &mut self.requests {
            Some(rx) => match rx.recv().await {
                Some(name) => name,
                None => std::future::pending().await,
            },
            None => std::future::pending().await,
        }
    }
}

/// The callers that never interrupt pass `std::future::pending()`.
impl From<std::future::Pending<()>> for Interrupts {
    fn from(_: std::future::Pending<()>) -> Interrupts {
        Interrupts::none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn delivers_each_request_and_none_never_resolves() {
        let (tx, mut one) = Interrupts::channel();
        tx.send("SIGTERM").unwrap();
        assert_eq!(one.next().await, "SIGTERM");
        let second = tokio::time::timeout(std::time::Duration::from_millis(50), one.next()).await;
        assert!(second.is_err(), "one signal, one interrupt");
        drop(tx);
        let closed = tokio::time::timeout(std::time::Duration::from_millis(50), one.next()).await;
        assert!(closed.is_err(), "a closed source never interrupts");
        let mut none = Interrupts::from(std::future::pending());
        let never = tokio::time::timeout(std::time::Duration::from_millis(50), none.next()).await;
        assert!(never.is_err());
    }
}
