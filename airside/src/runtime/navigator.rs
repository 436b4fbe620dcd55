//! What the vehicle flies on: the flight stack's estimator, or the simulator's truth as a
//! baseline (`[sim] estimator`).

use crate::fusion::Estimator;
use crate::sim::WorldTruth;
use crate::truth::TruthEstimator;

/// What the vehicle flies on: the flight stack's estimator, or the simulator's truth as a
/// baseline (`[sim] estimator`). Either is an [`Estimator`] to the controllers; only the truth
/// baseline is handed the truth, and the flight estimator has no way to receive it.
pub(super) enum Navigator {
    Filter(Box<dyn Estimator>),
    Truth(Box<TruthEstimator>),
}

impl Navigator {
    pub(super) fn observe_truth(&mut self, truth: &WorldTruth) {
        if let Self::Truth(t) = self {
            t.observe(truth);
        }
    }
}

impl std::ops::Deref for Navigator {
    type Target = dyn Estimator;
    fn deref(&self) -> &Self::Target {
        match self {
            Self::Filter(e) => e.as_ref(),
            Self::Truth(t) => t.as_ref(),
        }
    }
}

impl std::ops::DerefMut for Navigator {
    fn deref_mut(&mut self) -> &mut Self::Target {
        match self {
            Self::Filter(e) => e.as_mut(),
            Self::Truth(t) => t.as_mut(),
        }
    }
}
