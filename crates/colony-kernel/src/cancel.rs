//! Cancellation: a token the long loops poll, so a run asked to stop (SIGINT, SIGTERM) stops
//! within one iteration of whatever it is doing rather than at the end of the step.
//!
//! A [`Cancel`] names a flag the caller owns (a process's interrupt flag, or a test's); the
//! kernels only read it. A loop that sees it raised returns as if its budget were spent: its
//! answer is then not converged, and the caller, which knows it asked, abandons the work.

use std::sync::atomic::{AtomicBool, Ordering};

/// A cancellation token: never raised ([`Cancel::NEVER`]), or raised when its flag is set.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cancel(Option<&'static AtomicBool>);

impl Cancel {
    /// A token that is never raised.
    pub const NEVER: Self = Self(None);

    /// A token raised once `flag` is set.
    #[must_use]
    pub const fn on(flag: &'static AtomicBool) -> Self {
        Self(Some(flag))
    }

    /// Whether the work should stop now.
    #[must_use]
    #[inline]
    pub fn requested(self) -> bool {
        self.0.is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

impl PartialEq for Cancel {
    /// Two tokens are equal when they watch the same flag (or none).
    fn eq(&self, other: &Self) -> bool {
        match (self.0, other.0) {
            (None, None) => true,
            (Some(a), Some(b)) => std::ptr::eq(a, b),
            _ => false,
        }
    }
}

/// How much work a solve may do: a cap on its iterations, and the token polled with it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// Iterations (sweeps, inner steps or factorisations, as the solve counts them) allowed.
    pub iterations: u32,
    /// Polled each time the cap is.
    pub cancel: Cancel,
}

impl Budget {
    /// `iterations`, never cancelled.
    #[must_use]
    pub const fn of(iterations: u32) -> Self {
        Self {
            iterations,
            cancel: Cancel::NEVER,
        }
    }

    /// Whether a solve that has done `used` iterations must stop: the cap is reached or the
    /// work was cancelled.
    #[must_use]
    #[inline]
    pub fn spent(self, used: u32) -> bool {
        used >= self.iterations || self.cancel.requested()
    }

    /// The same token with `iterations` allowed.
    #[must_use]
    pub const fn with(self, iterations: u32) -> Self {
        Self {
            iterations,
            cancel: self.cancel,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Budget, Cancel};
    use std::sync::atomic::{AtomicBool, Ordering};

    #[test]
    fn a_budget_is_spent_at_its_cap_or_once_its_flag_is_raised() {
        static FLAG: AtomicBool = AtomicBool::new(false);
        let budget = Budget {
            iterations: 3,
            cancel: Cancel::on(&FLAG),
        };
        assert!(!budget.spent(2));
        assert!(budget.spent(3));
        FLAG.store(true, Ordering::Relaxed);
        assert!(budget.spent(0));
        assert!(!Budget::of(3).spent(0));
        assert_eq!(Cancel::on(&FLAG), Cancel::on(&FLAG));
        assert_ne!(Cancel::on(&FLAG), Cancel::NEVER);
    }
}
