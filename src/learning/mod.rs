//! The learner: Continuous Valued Q-learning (Takahashi, Takeda and Asada, 1999) and the
//! baseline it is compared with, as plain Rust over slices.
//!
//! * `simplex`: the Kuhn simplex's contribution values, a leaf the grid uses.
//! * `grid`: representative states and actions, and the contribution values of an input
//!   (section 3.1, eq. 2-4).
//! * `table`: the Q table and the greedy representative action of every row.
//! * `transition`: experiences (x, u, r, x', terminal), one or a batch, checked against a table.
//! * `sweep`: what a sweep of offline replay reads: its order and the cached contribution values.
//! * `learner`: the trait both learners implement, with its checked single and batch forms.
//! * `continuous`: the proposed learner (section 3.2, eq. 5-9).
//! * `tabular`: standard Q-learning on the nearest representative states (eq. 1).
//! * `replay`: replay of a fixed data set until the greedy policy is stable.
//! * `memory`: the experiences of online learning, stored and replayed as the agent goes.
//! * `timing`: the time to update (section 3.3).
//! * `pcg64`: numpy's PCG64 generator and the draws of an agent's exploration, value for value.
//! * `online`: the per-frame loop of online learning (epsilon-greedy action at each interval's
//!   opening, the time to update, eq. 9 and the memory's replay), one call per frame.
//! * `refine`: refinement of the state grid where the optimal action is discontinuous (the
//!   authors' follow-up): the measure, the data's support, the rule, and transfer of a table.
//!
//! Each file uses only the files listed before it.

pub mod continuous;
pub mod grid;
pub mod learner;
pub mod memory;
pub mod online;
pub mod pcg64;
pub mod refine;
pub mod replay;
pub mod simplex;
pub mod sweep;
pub mod table;
pub mod tabular;
pub mod timing;
pub mod transition;
