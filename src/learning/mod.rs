//! The learner: Continuous Valued Q-learning and its baseline.

pub mod continuous;
pub mod grid;
pub mod learner;
pub mod refine;
pub mod replay;
pub mod simplex;
pub mod sweep;
pub mod table;
pub mod tabular;
pub mod timing;
pub mod transition;
