//! cvq: Continuous Valued Q-learning (Takahashi, Takeda and Asada, 1999).
//!
//! The numerical core is plain Rust that knows nothing of Python, in two fields:
//!
//! * `learning`: the learner (representative states and contribution values, the Q table,
//!   the proposed learner of eq. 5-9 and the tabular baseline of eq. 1, offline replay, the
//!   time to update of section 3.3, and the authors' follow-up, refinement of the state grid).
//! * `vision`: the robot's pinhole camera of section 4.1 (optics, sphere images, windows,
//!   pybullet's matrices, colour segmentation).
//!
//! Below both, `input` reads and checks a user's arrays, for every module alike, and `error` is
//! the one error type. `bindings` exposes the core to Python as `cvq._core`.
//!
//! Every module uses only modules before it in this order, so no two use each other:
//! `error`, `input`; then `learning`'s `simplex`, `grid`, `table`, `transition`, `sweep`,
//! `learner`, `continuous` and `tabular`, `replay`, `memory`, `timing`, `pcg64`, `online`,
//! `refine` (its `measure` and `support`, then `rule`; `transfer`); `vision`'s `optics`,
//! `sphere`, `window`, then `matrices` and `segment`; last `bindings`.

pub mod error;
pub mod input;
pub mod learning;
pub mod vision;

mod bindings;

pub use error::CoreError;
pub use learning::continuous::ContinuousQ;
pub use learning::grid::{Dominant, Grid, Interpolation};
pub use learning::learner::Learner;
pub use learning::table::QTable;
pub use learning::tabular::TabularQ;
pub use learning::timing::{Reason, TimingRule, UpdateTiming};
pub use learning::transition::{Transition, Transitions};
