//! cvq: Continuous Valued Q-learning (Takahashi, Takeda and Asada, 1999).
//!
//! The numerical core is plain Rust that knows nothing of Python: `grid` (representative
//! states and actions, contribution values, eq. 2-4), `table` (the Q table and its per-row
//! argmax), `learner` (the trait both learners implement, transitions), `replay` (offline replay of a
//! fixed data set: `fit`'s sweeps and replay until the greedy policy is stable),
//! `continuous` (the proposed learner, eq. 5-9), `tabular` (standard Q-learning, eq. 1, the
//! baseline), `timing` (the time to update, section 3.3) and `vision` (the robot's pinhole
//! camera of section 4.1: sphere images, pybullet's matrices, colour segmentation); `input`
//! checks a user's arrays and `error` is the one error type. `refine` is the authors' follow-up
//! (the discontinuity measure, refinement of the state grid where it is large, transfer of a
//! table to the refined grid). `bindings` exposes them to Python as `cvq._core`.

pub mod continuous;
pub mod error;
pub mod grid;
pub mod input;
pub mod learner;
pub mod refine;
pub mod replay;
pub mod simplex;
pub mod table;
pub mod tabular;
pub mod timing;
pub mod vision;

mod bindings;

pub use continuous::ContinuousQ;
pub use error::CoreError;
pub use grid::{Dominant, Grid, Interpolation};
pub use learner::{Learner, Transition, Transitions};
pub use table::QTable;
pub use tabular::TabularQ;
pub use timing::{Reason, UpdateTiming};
