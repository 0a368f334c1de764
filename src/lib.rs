//! cvq: Continuous Valued Q-learning (Takahashi, Takeda and Asada, 1999).
//!
//! The numerical core is plain Rust that knows nothing of Python: `grid` (representative
//! states and actions, contribution values), `continuous` (the proposed learner), `tabular`
//! (standard Q-learning, the baseline), `timing` (the time to update, section 3.3), with the
//! shared table in `table`. `bindings` exposes them to Python as `cvq._core`.

pub mod continuous;
pub mod error;
pub mod grid;
pub mod rng;
pub mod table;
pub mod tabular;
pub mod timing;

mod bindings;

pub use continuous::ContinuousQ;
pub use error::CoreError;
pub use grid::Grid;
pub use table::{Learner, QTable, Transitions};
pub use tabular::TabularQ;
pub use timing::{Reason, UpdateTiming};
