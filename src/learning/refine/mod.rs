//! Refining the state space where the optimal action is discontinuous: the authors' follow-up
//! to the 1999 paper (Takeda, Nakamura, Imai, Ogasawara and Asada, "Enhanced continuous valued
//! Q-learning for real autonomous robots", Advanced Robotics 2000; "Continuous valued
//! Q-learning method able to incrementally refine state space", IROS 2001).
//!
//! Their finding: function-approximated Q-learning "potentially has a discontinuity problem of
//! optimal actions given a state". Eq. (6)-(7) blend the best representative actions of the
//! vertices around a state; where neighbouring representative states want very different
//! actions, the blend is an action neither wants (a turn left and a turn right average to
//! straight on), and where one vertex's best action is decided by nothing in the data, its
//! arbitrary action is blended into everything around it. Their fix: estimate where the
//! discontinuity of the optimal action takes place and refine the state space there. No code
//! of theirs is public; the measure and the rule are ours, documented in these files and in
//! `docs/refinement.md` (which also records how they were chosen).
//!
//! Four pieces, on plain slices and [`Grid`](crate::learning::grid::Grid):
//!
//! * `measure`: [`discontinuities`]. For every pair of neighbouring representative states
//!   (one step apart on one axis; an *edge* of the grid) it reports how far apart their greedy
//!   representative actions are (`distance`, in [0, 1]: the Euclidean distance of the two
//!   action vectors, each action axis scaled by the span of the representative actions, over
//!   sqrt(m)), and where along the edge the switch from one action to the other sits
//!   (`crossing`). For every representative state it reports how decided it is: the gap
//!   between its best and second-best Q (`gap`).
//! * `support`: how much of the data's start states each cell holds ([`cell_counts`]).
//! * `rule`: [`refine`], one round of breakpoint insertions where the measure is large,
//!   subject to data support.
//! * `transfer`: [`transfer`], a learned table carried to a refined grid by eq. (5), exact on
//!   the old vertices, so that learning continues rather than restarts.

mod measure;
mod rule;
mod support;
#[cfg(test)]
mod tests;
mod transfer;

pub use measure::{best_and_gap, discontinuities, Discontinuities, Edge, TableView};
pub use rule::{refine, Cause, Insertion, RefineOptions, Refinement, MIN_FRACTION, POSITIONS};
pub use support::{cell_counts, check_data, data_from_array};
pub use transfer::{transfer, transfer_array};
