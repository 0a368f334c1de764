//! cvq: Continuous Valued Q-learning (Takahashi, Takeda and Asada, 1999).
//!
//! The numerical core is plain Rust that knows nothing of Python: `grid` (representative
//! states and actions, contribution values, eq. 2-4), `table` (the Q table and its per-row
//! argmax), `learner` (the trait both learners implement, transitions), `replay` (offline replay of a
//! fixed data set: `fit`'s sweeps and replay until the greedy policy is stable),
//! `continuous` (the proposed learner, eq. 5-9), `tabular` (standard Q-learning, eq. 1, the
//! baseline), `timing` (the time to update, section 3.3) and `camera` (the robot's pinhole
//! camera of section 4.1: sphere images, pybullet's matrices, colour segmentation); `input`
//! checks a user's arrays and `error` is the one error type. `refine` is the authors' follow-up
//! (the discontinuity measure, refinement of the state grid where it is large, transfer of a
//! table to the refined grid). `bindings` exposes them to Python as `cvq._core`.

pub mod camera;
pub mod error;
pub mod input;
pub mod learning;
pub mod outline;

mod bindings;

pub use error::CoreError;
pub use learning::continuous::ContinuousQ;
pub use learning::grid::{Dominant, Grid, Interpolation};
pub use learning::learner::Learner;
pub use learning::table::QTable;
pub use learning::tabular::TabularQ;
pub use learning::timing::{Reason, TimingRule, UpdateTiming};
pub use learning::transition::{Transition, Transitions};
