//! Cooperative interruption of a long call (Ctrl-C in Python).
//!
//! A front end that can be interrupted runs a call on threads that carry a
//! [`Token`] ([`set_for_thread`]: the calling thread and every worker of the
//! rayon pool it runs the call in). The long loops of the core call
//! [`check`] once per chunk of work (a few milliseconds); once the token is
//! set, `check` unwinds with an [`Interrupted`] payload through
//! `std::panic::resume_unwind`, which runs no panic hook (nothing printed).
//! The front end catches it, discards whatever the call had made and reports
//! the interruption. Outputs are written as a set (export), so an
//! interrupted write leaves the folder as it was. Threads without a token
//! (the CLI, tests, other callers) never unwind here.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Set to interrupt the call running with it.
pub type Token = Arc<AtomicBool>;

/// The unwinding payload of an interrupted call.
#[derive(Debug)]
pub struct Interrupted;

thread_local! {
    static TOKEN: RefCell<Option<Token>> = const { RefCell::new(None) };
}

/// Gives this thread the token that [`check`] looks at (`None`: none).
pub fn set_for_thread(token: Option<Token>) {
    TOKEN.with(|t| *t.borrow_mut() = token);
}

/// Whether this thread's call has been asked to stop.
pub fn requested() -> bool {
    TOKEN.with(|t| t.borrow().as_ref().is_some_and(|t| t.load(Ordering::Relaxed)))
}

/// Unwinds (without a panic message) if this thread's call was interrupted.
pub fn check() {
    if requested() {
        std::panic::resume_unwind(Box::new(Interrupted));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_token_unwinds_with_its_payload_and_no_token_never_does() {
        set_for_thread(None);
        check();
        let token: Token = Arc::new(AtomicBool::new(false));
        set_for_thread(Some(token.clone()));
        check();
        token.store(true, Ordering::Relaxed);
        let caught = std::panic::catch_unwind(check).unwrap_err();
        assert!(caught.downcast_ref::<Interrupted>().is_some());
        set_for_thread(None);
        check();
    }
}
