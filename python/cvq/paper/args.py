"""The settings of one reproduction: :class:`Args`, its choices, and the checks of its fields.

Every choice is declared once: a ``Literal`` field whose values come from the one tuple that
owns them (``cvq.envs.CAMERA_MODES``, ``cvq.data.EXPLORE_MODES``, :data:`COLLECT_GOAL_MODES`).
``cvq reproduce --set``, ``cvq study --set/--sweep``, their help and :func:`check_fields` read
the fields' types from here; :func:`cvq.paper.experiment.check` adds the checks that need the
env and a learner built from the settings.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Dict, Literal, Optional, Tuple, Union, get_args, get_origin, get_type_hints

from cvq import refinement
from cvq.collection import EXPLORE_MODES
from cvq.envs import CAMERA_MODES
from cvq.envs.collection import BallChaseCollection
from cvq.envs.shoot_collection import BallShootCollection
from cvq.space_grids import Interpolation

__all__ = ["Args", "TASKS", "TASK_DEFAULTS", "QUICK_DEFAULTS", "COLLECT_GOAL_MODES", "MAX_SEED", "field_types", "choices", "check_value", "check_fields"]

Task = Literal["chase", "shoot"]
#: the experiment's tasks: the paper's ball chasing (``cvq/BallChase-v0``) and shooting
#: (``cvq/BallShoot-v0``, docs/shoot.md)
TASKS: Tuple[str, ...] = get_args(Task)
CollectGoal = Literal["terminal", "continue"]
#: what the goal does during collection (see :attr:`Args.collect_goal`)
COLLECT_GOAL_MODES: Tuple[str, ...] = get_args(CollectGoal)
Camera = Literal[CAMERA_MODES]  # type: ignore[valid-type]
Explore = Literal[EXPLORE_MODES]  # type: ignore[valid-type]
MAX_SEED = 2**31 - 1
#: fields that count something: at least 1 (None, where allowed, keeps a default)
#: the env's recommended collection: the collection settings' defaults
RECOMMENDED = BallChaseCollection()
SHOOT_RECOMMENDED = BallShootCollection()
#: the fields whose default (None in :class:`Args`) depends on the task
TASK_DEFAULTS: Dict[str, Dict[str, Any]] = {
    "chase": dict(state_num=(9, 9), action_num=(5, 5), collect_frames=400_000, collect_streams=2, batch_camera="render"),
    "shoot": dict(state_num=(7, 5, 7, 5), action_num=(3, 3), collect_frames=400_000, collect_streams=1,
                   batch_camera="analytic"),
}
#: the state's dimension per task: the ball's centroid; the ball's and the goal's centroids
STATE_AXES: Dict[str, int] = {"chase": 2, "shoot": 4}
#: what ``--quick`` changes, per task
QUICK_DEFAULTS: Dict[str, Dict[str, Any]] = {
    "chase": dict(collect_frames=120_000, batch_starts=50, batch_camera="analytic"),
    "shoot": dict(collect_frames=60_000, batch_starts=20, batch_camera="analytic"),
}
COUNTS = ("collect_frames", "collect_streams", "timeout", "max_sweeps", "patience", "refine_min_experiences", "eval_frames",
          "batch_starts", "workers", "fig9_frames", "anneal_every", "anneal_tail", "collect_episode_frames")


@dataclass
class Args:
    """Arguments of the reproduction; ``Args.quick()`` gives the --quick variant."""

    out: str = "runs/reproduce"
    """output folder (figures, metrics.json, dataset.npz, agents)"""
    seed: int = 0
    """seed of everything: collection resets and actions, learners, evaluation starts"""
    task: Task = "chase"
    """the experiment: "chase" (the paper's section 4 on cvq/BallChase-v0) or "shoot" (cvq/BallShoot-v0,
    docs/shoot.md); the fields whose default is None take the task's (``TASK_DEFAULTS``)"""
    collect_frames: Optional[int] = None
    """frames (1/30 s each) of random exploration to collect (paper: random action selection);
    None: the task's (chase 400,000, shoot 400,000)"""
    collect_streams: Optional[int] = None
    """seeded streams the collection frames are split into, each in its own process (at most
    ``workers`` at a time; ``cvq.streams.collect_streams``): the same data set for the same seed
    and streams whatever the processes; 1 is the single stream of ``cvq.data.collect``. None: the
    task's (chase 2; shoot 1, the stream its LEM schedule was tuned and reported on)"""
    collect_camera: Camera = "analytic"
    """camera of the collection env: "analytic" (projected centroid, fast) or "render" (segmented image)"""
    collect_distance: Tuple[float, float] = RECOMMENDED.start_distance_range
    """collection episodes start with the ball at a distance uniform in this range (m; the env's
    start_distance_range, bearing uniform over the env's default +-35 deg). The env's default lower
    bound leaves the lower part of the image, the goal included, nearly unexplored by random
    actions. The collection settings' defaults are the env's recommended collection
    (``cvq.envs.collection.BallChaseCollection``, what ``cvq.data.collect`` follows)"""
    collect_goal: CollectGoal = "terminal" if RECOMMENDED.terminate_on_goal else "continue"
    """what the goal does during *collection* only: "terminal" (the goal frame ends the episode, as
    the env's gymnasium episode does; no experience starts at the goal) or "continue" (the env's
    terminate_on_goal=False: the goal frame pays 1 as before and the experience bootstraps, the
    episode goes on with random actions; only losing the ball or the time limit restart it, as with
    a real robot exploring through the goal). Evaluation is the same either way. The paper's
    reading is "terminal" with "uniform" exploration and no goal starts (docs/reproduction.md)"""
    explore: Explore = RECOMMENDED.explore
    """how collection draws each interval's random action (paper: "action selection during the
    learning was random"): "uniform" (uniform over the continuous torque box [-1, 1]^2),
    "representative" (uniform among the action_num representative actions, the Q-learner's action
    set A, so the exact zero torque (0, 0) is drawn 1/25 of the time with 5 x 5) or "mixture" (one
    or the other with probability 1/2 per interval). Held until the next update time either way;
    all learners get the same data set; evaluation is unchanged. The paper's reading is uniform."""
    collect_goal_starts: float = RECOMMENDED.goal_starts
    """share of the collection episodes that start with the ball near the goal, the robot at rest
    (``cvq.envs.goal_starts``; the env's own random start keeps the ball away from the goal), so
    that exploration experiences holding still there; the rest start as ``collect_distance`` says.
    The paper's reading: 0"""
    collect_ramp: float = 0.5
    """shoot: learning from easy missions, the share of the collection's frames over which the start
    difficulty ramps from 0 to 1 (``cvq.envs.shoot_collection.BallShootCollection``); 0: no schedule,
    every start's difficulty uniform in [0, 1]"""
    collect_revisit: float = SHOOT_RECOMMENDED.revisit
    """shoot: share of the collection episodes whose difficulty is drawn uniform in [0, ramp] (the
    missions learnt so far) instead of at the ramp's current difficulty"""
    collect_episode_frames: Optional[int] = SHOOT_RECOMMENDED.episode_frames
    """shoot: frames after which a collection episode is cut (None: the env's 600-frame limit)"""
    state_num: Optional[Tuple[int, ...]] = None
    """representative states per observation axis; None: the task's (chase: 9 x 9, the paper's;
    shoot: ball x, ball y, goal x, goal y)"""
    interpolation: Interpolation = "multilinear"
    """the state grid's interpolation of the contribution values: "multilinear" (the paper's, 2^n
    vertices) or "simplex" (the n + 1 vertices of the Kuhn simplex holding the state)"""
    action_num: Optional[Tuple[int, int]] = None
    """representative torques per wheel; None: the task's (chase: 5 x 5 over [-1, 1]^2, the paper's;
    shoot: 3 x 3)"""
    alpha: float = 0.2
    """learning rate (paper: 0.2, constant)"""
    gamma: float = 0.9
    """discount factor per update interval (paper: 0.9)"""
    timeout: int = 30
    """update timing: frames without a state change before an update is forced (section 3.3)"""
    hysteresis: float = 0.01
    """update timing: fall of the dominant contribution below its maximum that marks a peak"""
    max_sweeps: int = 300
    """offline replay: at most this many sweeps over the data set"""
    patience: int = 5
    """offline replay: stop once the greedy policies have not changed for this many sweeps"""
    shuffle: bool = False
    """offline replay: shuffle each sweep (seeded) instead of the recorded order"""
    refine_rounds: int = 0
    """cvq_annealed: rounds of measure, refine, refit of its state grid before the annealing
    (``Agent.refine``); 0: the paper's grid (why: docs/research/goal-stop.md)"""
    refine_threshold: float = refinement.THRESHOLD
    """cvq_annealed: greedy-action distance (in [0, 1]) that makes an edge discontinuous"""
    refine_min_experiences: int = refinement.MIN_EXPERIENCES
    """cvq_annealed: the least start states a refined cell must hold"""
    goal_box: Optional[float] = None
    """cvq_annealed: its state grid gets breakpoints at the goal +- goal_box x the goal tolerance on
    each image axis before learning (``Agent.refine_around``), so that the experiences inside the
    goal disc update only the representative states of the goal's box; None: the paper's grid"""
    goal_attribution: Optional[float] = 1.0
    """cvq_annealed: experiences that start within goal_attribution x the goal tolerance of the
    goal are replayed from the goal's representative state (``cvq.goal.attribute_to_goal``), so
    that the goal disc's reward reaches no neighbouring representative state through eq. (9);
    None: every experience from where it started (the paper's; why: docs/research/goal-resolution.md).
    The chase task only: the shoot task's goal is a place on the field, not a point of the image"""
    anneal_halvings: Optional[int] = 3
    """cvq_annealed: after the fit, replay on with alpha halved this many times (``Agent.anneal``),
    every ``anneal_every`` sweeps, then ``anneal_tail`` sweeps at the last alpha; None: no annealing"""
    anneal_every: int = 10
    """cvq_annealed: sweeps at each alpha of the annealing"""
    anneal_tail: int = 20
    """cvq_annealed: sweeps at the annealing's last alpha"""
    goal_tolerance: Optional[float] = None
    """goal tolerance (px) of the env; None keeps the env's default"""
    eval_frames: Optional[int] = None
    """length of every evaluation run in frames; None = the env's time limit (max_episode_steps, 400 = 13.3 s)"""
    step_distance: float = 3.0
    """step response: ball distance from the robot (m) (paper: 3 m)"""
    step_bearing: float = 10.0
    """step response: ball bearing (degrees, positive to the robot's left)"""
    batch_starts: int = 50
    """number of seeded starts for the statistics (ball step_distance away, bearings spread across the view)"""
    batch_camera: Optional[Camera] = None
    """camera of the batch runs: "render" (the real pipeline) or "analytic" (faster); None: the
    task's (chase render, shoot analytic)"""
    bearing_fraction: float = 0.8
    """batch bearings are spread evenly over +-bearing_fraction x the widest bearing still in view at step_distance"""
    workers: int = 2
    """processes for the collection streams and the batch runs (1 = in this process)"""
    fig9_frames: int = 240
    """figure 9: frames of the run in which the ball is pushed from one side to the other"""
    fig9_push_frame: int = 75
    """figure 9: frame at which the ball is pushed"""
    fig9_distance: float = 2.0
    """figure 9: initial ball distance (m); it starts at 0.7 x the widest visible bearing, on the left"""
    fig9_push_speed: float = 1.5
    """figure 9: sideways speed (m/s, to the robot's right) given to the ball at fig9_push_frame"""
    progress: bool = True
    """show progress bars"""
    figures: bool = True
    """write figures 5-9; False skips the figure stage (``cvq study`` runs, unless ``--figures``)"""

    def __post_init__(self) -> None:
        for key, value in TASK_DEFAULTS.get(self.task, {}).items():
            if getattr(self, key) is None:
                setattr(self, key, value)

    @classmethod
    def quick(cls, **kw) -> "Args":
        """Small settings for tests and the notebook (``cvq reproduce --quick``): fewer frames of
        collection, the analytic camera for the batch (``QUICK_DEFAULTS`` of the task)."""
        base: Dict[str, Any] = dict(QUICK_DEFAULTS.get(kw.get("task", "chase"), {}))
        base.update(kw)
        return cls(**base)


def field_types() -> Dict[str, Any]:
    """Every field of :class:`Args` and its type (``Literal[...]`` for the choices)."""
    hints = get_type_hints(Args)
    return {f.name: hints[f.name] for f in dataclasses.fields(Args)}


def strip_optional(hint: Any) -> Tuple[Any, bool]:
    """``(T, True)`` for ``Optional[T]``, else ``(hint, False)``."""
    if get_origin(hint) is Union:
        inner = [a for a in get_args(hint) if a is not type(None)]
        if len(inner) == 1:
            return inner[0], True
    return hint, False


def choices(hint: Any) -> Optional[Tuple[str, ...]]:
    """The values of a ``Literal`` field type, else None."""
    inner = strip_optional(hint)[0]
    return tuple(get_args(inner)) if get_origin(inner) is Literal else None


def check_value(key: str, value: Any, hint: Any) -> None:
    """TypeError unless ``value`` is of the field type ``hint``; ValueError for a value outside
    a ``Literal``'s choices or a number that is not finite."""
    inner, optional = strip_optional(hint)
    if value is None and optional:
        return
    if get_origin(inner) is tuple:
        types = get_args(inner)
        if len(types) == 2 and types[1] is Ellipsis:  # Tuple[T, ...]: any length >= 1
            types = (types[0],) * (len(value) if isinstance(value, (tuple, list)) and value else 1)
        if not isinstance(value, (tuple, list)) or len(value) != len(types):
            raise TypeError(f"{key} takes {len(types)} values, got {value!r}")
        for v, ty in zip(value, types):
            check_value(key, v, ty)
        return
    allowed = choices(inner)
    if allowed is not None:
        if value not in allowed:
            raise ValueError(f"{key} must be one of {', '.join(allowed)}, got {value!r}")
        return
    ok = {bool: lambda v: isinstance(v, bool), int: lambda v: isinstance(v, int) and not isinstance(v, bool),
          float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
          str: lambda v: isinstance(v, str)}.get(inner, lambda v: True)
    if not ok(value):
        raise TypeError(f"{key} must be of type {getattr(inner, '__name__', inner)}, got {value!r}")
    if inner is float and not math.isfinite(value):
        raise ValueError(f"{key} must be a finite number, got {value!r}")


def check_fields(args: Args) -> None:
    """Every field of ``args`` of its type and within its range (the checks that need no env and
    no learner; :func:`cvq.paper.experiment.check` does those). TypeError / ValueError naming
    the field."""
    for key, hint in field_types().items():
        check_value(key, getattr(args, key), hint)
    axes = STATE_AXES[args.task]
    if len(args.state_num) != axes:
        raise TypeError(f"state_num takes {axes} values (the {args.task} task's {axes}-D state), got "
                        f"{tuple(args.state_num)!r}")
    for key in COUNTS:
        value = getattr(args, key)
        if value is not None and value < 1:
            raise ValueError(f"{key} must be >= 1, got {value}")
    if args.collect_streams > args.collect_frames:
        raise ValueError(f"collect_streams must be at most collect_frames={args.collect_frames} (a stream "
                         f"needs a frame), got {args.collect_streams}")
    if not 0 <= args.seed <= MAX_SEED:
        raise ValueError(f"seed must be an integer from 0 to 2^31-1, got {args.seed}")
    if args.refine_rounds < 0:  # as refinement.refine checks it
        raise ValueError(f"refine_rounds must be >= 0, got {args.refine_rounds}")
    if args.goal_box is not None and not args.goal_box > 0:
        raise ValueError(f"goal_box must be > 0 (a multiple of the goal tolerance) or None, got {args.goal_box}")
    if args.goal_attribution is not None and not args.goal_attribution > 0:
        raise ValueError(f"goal_attribution must be > 0 (a multiple of the goal tolerance) or None, "
                         f"got {args.goal_attribution}")
    if args.anneal_halvings is not None and args.anneal_halvings < 0:
        raise ValueError(f"anneal_halvings must be >= 0 (or None), got {args.anneal_halvings}")
    if not 0 <= args.collect_goal_starts <= 1:
        raise ValueError(f"collect_goal_starts must be a share in [0, 1], got {args.collect_goal_starts}")
    for key in ("collect_ramp", "collect_revisit"):
        if not 0 <= getattr(args, key) <= 1:
            raise ValueError(f"{key} must be a share in [0, 1], got {getattr(args, key)}")
    if not 0 < args.bearing_fraction <= 1:
        raise ValueError(f"bearing_fraction must be in (0, 1], got {args.bearing_fraction}")
    if args.goal_tolerance is not None and not args.goal_tolerance > 0:
        raise ValueError(f"goal_tolerance must be > 0 px (or None), got {args.goal_tolerance}")
    if not 1 <= args.fig9_push_frame <= args.fig9_frames:
        raise ValueError(f"fig9_push_frame must be in [1, fig9_frames={args.fig9_frames}], got {args.fig9_push_frame}")
