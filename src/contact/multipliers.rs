//! Augmented-Lagrangian multipliers of a contact term, with what a retried
//! load step needs to take an update back.
//!
//! Why: the multipliers are updated after every converged load step (the
//! next step starts from them), so a step begins out of balance by the
//! force of that update, ε·|g|·A summed over the penetrating nodes. Where
//! that imbalance is large (the contact set is still changing late in the
//! loading), the step can fail however small the load increment is, and a
//! cutback alone cannot help: it retries the same imbalance. On a failed
//! step the term therefore returns to the multipliers its last accepted
//! state is in equilibrium with, so a retry is a pure load continuation,
//! and it applies only a fraction ω of later updates (ω halves on each
//! failure and doubles back after each converged step, up to 1).

use std::ops::Deref;

use super::Augmentation;

/// Values that can move a fraction of the way towards other values.
pub(crate) trait Blend: Clone {
    /// `self + w (next − self)`.
    fn towards(&self, next: &Self, w: f64) -> Self;
}

impl Blend for Vec<f64> {
    fn towards(&self, next: &Self, w: f64) -> Self {
        self.iter()
            .zip(next)
            // a full update takes `next` exactly (a + (b − a) may differ
            // from b in the last bit), as before damping existed
            .map(|(a, b)| if w >= 1.0 { *b } else { a + w * (b - a) })
            .collect()
    }
}

impl Blend for Vec<Vec<f64>> {
    fn towards(&self, next: &Self, w: f64) -> Self {
        self.iter()
            .zip(next)
            .map(|(a, b)| a.towards(b, w))
            .collect()
    }
}

/// Multipliers in use, those of the last accepted equilibrium, the update
/// fraction ω and the number of updates made at λ = 1.
#[derive(Debug, Clone)]
pub(crate) struct Multipliers<T> {
    current: T,
    equilibrium: T,
    fraction: f64,
    updates_at_end: usize,
}

impl<T> Deref for Multipliers<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.current
    }
}

impl<T: Blend> Multipliers<T> {
    /// Starting multipliers (zeros) with full updates.
    pub(crate) fn new(initial: T) -> Self {
        Self {
            equilibrium: initial.clone(),
            current: initial,
            fraction: 1.0,
            updates_at_end: 0,
        }
    }

    /// Number of updates made at λ = 1.
    pub(crate) fn updates_at_end(&self) -> usize {
        self.updates_at_end
    }

    /// The decision after a step converged at `load_factor` with largest
    /// penetration `max_penetration`, `next` being the full Uzawa update
    /// ⟨λ − ε g⟩: on intermediate steps the update (a fraction ω of it)
    /// warm-starts the next step; at λ = 1 it is taken, and the step
    /// re-equilibrated (returns `true`), while the penetration exceeds the
    /// gap tolerance and updates remain.
    pub(crate) fn accept(
        &mut self,
        aug: &Augmentation,
        load_factor: f64,
        max_penetration: f64,
        next: T,
    ) -> bool {
        if load_factor < 1.0 - 1e-12 {
            self.equilibrium = self.current.clone();
            self.take(&next);
            return false;
        }
        if max_penetration <= aug.gap_tolerance || self.updates_at_end >= aug.max_updates {
            // keep the multipliers the equilibrium was computed with
            return false;
        }
        self.updates_at_end += 1;
        self.take(&next);
        true
    }

    /// Moves the multipliers a fraction ω towards `next`, and lets ω grow
    /// back towards 1.
    fn take(&mut self, next: &T) {
        self.current = self.current.towards(next, self.fraction);
        self.fraction = (2.0 * self.fraction).min(1.0);
    }

    /// A step failed and will be retried from the last accepted state:
    /// take back every update made since, and halve ω.
    pub(crate) fn step_abandoned(&mut self) {
        self.current = self.equilibrium.clone();
        self.fraction *= 0.5;
        self.updates_at_end = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AUG: Augmentation = Augmentation {
        gap_tolerance: 1e-3,
        max_updates: 3,
    };

    #[test]
    fn intermediate_update_warm_starts_and_a_failure_takes_it_back() {
        let mut m = Multipliers::new(vec![0.0, 0.0]);
        assert!(!m.accept(&AUG, 0.5, 0.1, vec![2.0, 4.0]));
        assert_eq!(*m, vec![2.0, 4.0]);
        m.step_abandoned();
        assert_eq!(
            *m,
            vec![0.0, 0.0],
            "back to the multipliers of the equilibrium"
        );
        // the next update is halved, the one after is full again
        assert!(!m.accept(&AUG, 0.6, 0.1, vec![2.0, 4.0]));
        assert_eq!(*m, vec![1.0, 2.0]);
        assert!(!m.accept(&AUG, 0.7, 0.1, vec![3.0, 6.0]));
        assert_eq!(*m, vec![3.0, 6.0]);
    }

    #[test]
    fn final_updates_stop_at_the_gap_tolerance_or_the_limit() {
        let mut m = Multipliers::new(vec![vec![0.0]]);
        assert!(
            !m.accept(&AUG, 1.0, 1e-4, vec![vec![5.0]]),
            "already within tolerance"
        );
        assert_eq!(*m, vec![vec![0.0]]);
        for i in 1..=3 {
            assert!(m.accept(&AUG, 1.0, 0.1, vec![vec![i as f64]]));
        }
        assert_eq!(m.updates_at_end(), 3);
        assert!(!m.accept(&AUG, 1.0, 0.1, vec![vec![9.0]]), "limit reached");
        assert_eq!(*m, vec![vec![3.0]]);
        // a failure at λ = 1 returns to the multipliers of the last
        // intermediate equilibrium (here the initial zeros)
        m.step_abandoned();
        assert_eq!(*m, vec![vec![0.0]]);
        assert_eq!(m.updates_at_end(), 0);
    }
}
