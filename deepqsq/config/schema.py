"""The configuration tree: frozen dataclasses, one per section, a docstring per field.

A run is described by one :class:`Config`, loaded from YAML and overridden from the
command line (``--set safety.beta=0.5``); see :mod:`deepqsq.config.loader`. Every key
is validated: an unknown key or a value of the wrong type is an error naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Literal

from deepqsq.config.checks import need, read_only_with
from deepqsq.errors import ConfigError


@dataclass(frozen=True)
class EnvConfig:
    """The environment."""

    id: str = "deepqsq/SafeAbsorbingGrid-v0"
    """A registered gymnasium id, ``explicit:PATH`` or ``prism:PATH``."""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for the environment (e.g. ``{stochastic: true}``)."""


@dataclass(frozen=True)
class TaskConfig:
    """The LTL task and the reward design (Eq. 11-15)."""

    formula: str | None = None
    """LTL formula in Spot syntax; None: the paper's formula for the paper's grids."""
    name: str | None = None
    """A registered task instead of a formula (``deepqsq tasks`` lists them, e.g.
    ``office/t3``); task.formula must then be unset."""
    unsafe: tuple[str, ...] | None = None
    """Unsafe labels L_us (Eq. 17); None: the propositions that alone violate the safety part."""
    r_F: float = 0.99
    """Discount on accepting transitions; their reward is 1 - r_F (Eq. 11-12)."""
    gamma_F: float = 0.99999
    """Discount on all other transitions (Eq. 12)."""
    shaping: bool = False
    """Add the shaping reward of Eq. 13-15."""
    on_violation: Literal["continue", "terminate"] = "continue"
    """After the automaton enters a rejecting sink: keep going (the paper) or end the episode."""
    on_accept: Literal["continue", "terminate"] = "continue"
    """After the automaton enters a state where the task is done (co-safe tasks: an accepting
    state it never leaves): keep going or end the episode there (the Reward Machines benchmark)."""
    max_automaton_states: int = 20_000
    """Refuse formulas whose automata (deterministic, LDGBA, E-LDGBA) pass this many states."""

    def __post_init__(self) -> None:
        need(self.max_automaton_states >= 1, "task.max_automaton_states", "must be at least 1")
        need(0 < self.r_F < 1, "task.r_F", f"= {self.r_F} must lie in (0, 1)")
        need(0 < self.gamma_F <= 1, "task.gamma_F", f"= {self.gamma_F} must lie in (0, 1]")


@dataclass(frozen=True)
class AgentConfig:
    """The learner."""

    kind: str = "tabular"
    """A learner registered by name (:func:`deepqsq.training.learners.register_learner`):
    built in are tabular (Q-learning over product states, Algorithm 1), dqn (Double DQN,
    section dqn) and ppo (section ppo); an unknown name is refused when the run is prepared."""
    learning_rate: Literal["count", "power", "constant"] = "count"
    """Tabular: learning rate 1/Count(x, u) (Algorithm 1), Count(x, u)^-alpha (power) or alpha (constant)."""
    alpha: float = 0.1
    """Tabular: the constant learning rate, or the exponent of learning_rate: power (in (0.5, 1])."""
    epsilon_actions: Literal["learned", "paper"] = "learned"
    """Tabular: ε-actions: learned like the others (docs/paper.md R11) or taken whenever available (Alg. 1 line 18)."""
    counterfactual: bool = False
    """Learn each environment move also as it would have been in every other live automaton
    state (the automaton is known): tabular, one more Eq. 24 update per state; dqn, one more
    stored transition per state. Both also learn the ε-moves those states offer."""
    planning_sweeps: int = 0
    """Before each episode, this many sweeps of value iteration over the product on the
    learned model; 0: none (Algorithm 1). Tabular: on the MLE counts of Eq. 18, into Q
    (with q_init above every value it is R-max-style exploration). dqn (grids, with
    safety.enabled): on the learned transition network, and the Q-network also fits the
    planned values (docs/exploration.md)."""
    q_init: float = 0.0
    """Tabular: the initial Q of every pair (Algorithm 1: 0). Above the largest value a
    policy can reach (1 with the default reward) it is optimism: untried pairs look best.
    Pairs in a rejecting sink of the automaton, or where the task is done, start at 0:
    their value is known."""

    def __post_init__(self) -> None:
        need(0 < self.alpha <= 1, "agent.alpha", f"= {self.alpha} must lie in (0, 1]")
        if self.learning_rate == "power":
            need(self.alpha > 0.5, "agent.alpha", f"= {self.alpha} must lie in (0.5, 1] for learning_rate: power")
        need(self.planning_sweeps >= 0, "agent.planning_sweeps", f"= {self.planning_sweeps} must be 0 or more")


@dataclass(frozen=True)
class ExploreConfig:
    """The action selector (Eq. 25) and its schedule."""

    kind: str = "egreedy"
    """A selector registered by name (:func:`deepqsq.explore.registry.register_selector`):
    built in are egreedy (Eq. 25), boltzmann (softmax of Q + beta Q_s), quantum
    (Algorithm 2) and greedy; an unknown name is refused when the run is prepared."""
    schedule: Literal["inverse", "constant", "linear", "exponential"] = "inverse"
    """inverse: start / episode (Algorithm 1's 1/episode); or constant, linear, exponential from start to end."""
    start: float = 1.0
    """The exploration parameter (ε, the Boltzmann temperature, the quantum noise p) at the first episode."""
    end: float = 0.01
    """Its value at the end of the decay (linear, exponential)."""
    decay_episodes: int = 0
    """Episodes over which linear / exponential decay; 0: all episodes."""
    copy_spread: float = 1.0
    """Deep ε-greedy only: the copies of a run explore on a geometric ladder around the
    scheduled ε, copy i of n with ε · copy_spread^(1 - 2i/(n - 1)) (capped at 1), from
    copy_spread times ε down to ε / copy_spread (1: every copy at ε; other values need
    dqn.n_envs above 1). A few copies keep exploring while most act nearly greedily."""

    def __post_init__(self) -> None:
        need(self.start >= 0, "explore.start", f"= {self.start} must be 0 or more")
        need(self.end >= 0, "explore.end", f"= {self.end} must be 0 or more")
        need(self.decay_episodes >= 0, "explore.decay_episodes", f"= {self.decay_episodes} must be 0 or more")
        if self.kind in ("egreedy", "quantum"):
            what = "an ε" if self.kind == "egreedy" else "a noise probability"
            need(self.start <= 1, "explore.start", f"= {self.start} is {what} and must be at most 1")
            need(self.end <= 1, "explore.end", f"= {self.end} is {what} and must be at most 1")
        need(self.copy_spread >= 1, "explore.copy_spread", f"= {self.copy_spread} must be 1 or more")
        if self.schedule == "exponential":
            need(self.start > 0 and self.end > 0, "explore.end", "must be positive for an exponential schedule")

    def check(self, c: Config) -> None:
        """Conflicts: a per-copy ladder is for ε-greedy DQN with several copies."""
        need(
            self.copy_spread == 1 or (self.kind == "egreedy" and c.agent.kind == "dqn"),
            "explore.copy_spread",
            f"= {self.copy_spread}: a per-copy ε ladder is for explore.kind egreedy with agent.kind dqn "
            "(set explore.copy_spread=1)",
        )
        need(
            self.copy_spread == 1 or c.agent.kind != "dqn" or c.dqn.n_envs > 1,
            "explore.copy_spread",
            f"= {self.copy_spread}: a ladder needs several copies (dqn.n_envs = 1); set explore.copy_spread=1",
        )


@dataclass(frozen=True)
class BonusConfig:
    """Exploration bonus: a second, intrinsic value learned beside Q and added to the score
    the selector ranks (``Q + beta Q_s + Q_int``); the task's Q, its reward and every
    reported metric stay as without it.
    """

    kind: Literal["none", "count", "rnd"] = "none"
    """none; count (tabular): the intrinsic reward scale / sqrt(N) (MBIE-EB style) with N
    the visit count of the pair just updated (see key); rnd (dqn): scale times the
    normalised error of random network distillation on the state entered."""
    scale: float = 0.1
    """The bonus of a pair tried once (0 or more); untried pairs start at scale / (1 - gamma)."""
    gamma: float = 0.9
    """The discount of the intrinsic value, in [0, 1): how far ahead novelty pulls."""
    key: Literal["product", "env"] = "product"
    """What novelty is measured on: the product pair ((s, e), u) (rnd: the product state), or
    the environment pair (s, a) (rnd: the environment state), shared by all automaton
    states; ε-moves get no bonus."""

    def __post_init__(self) -> None:
        need(self.scale >= 0, "bonus.scale", f"= {self.scale} must be 0 or more")
        need(0 <= self.gamma < 1, "bonus.gamma", f"= {self.gamma} must lie in [0, 1)")

    def check(self, c: Config) -> None:
        """Conflicts: the count bonus is tabular, random network distillation deep."""
        for kind, learner, other in (("count", "tabular", "rnd"), ("rnd", "dqn", "count")):
            need(
                self.kind != kind or c.agent.kind == learner,
                "bonus.kind",
                f"= {kind} is not used by agent.kind: {c.agent.kind} (it applies to agent.kind: {learner}; "
                f"this learner's bonus is bonus.kind: {other})",
            )


@dataclass(frozen=True)
class DQNConfig:
    """Double DQN over the product's flattened observation (agent.kind: dqn)."""

    hidden: tuple[int, ...] = (256, 256)
    """Hidden layer sizes of the Q-network."""
    dueling: bool = False
    """A dueling Q-network: the hidden layers, then a state value and action advantages,
    Q = V + A - mean(A) (the Reward Machines benchmark's DQN uses one)."""
    lr: float = 5e-4
    """Adam learning rate (of the Q-network: at the start, with dqn.lr_decay_steps)."""
    lr_end: float = 0.0
    """With dqn.lr_decay_steps: the Q-network's learning rate once the run has taken that
    many environment steps (all copies), reached linearly from dqn.lr and then kept; in
    (0, 1] (refused without dqn.lr_decay_steps)."""
    lr_decay_steps: int = 0
    """Environment steps (all copies) over which the Q-network's learning rate goes
    linearly from dqn.lr to dqn.lr_end (0: dqn.lr throughout), from dqn.lr_decay_start
    on. Less change to the network late in training, so a greedy policy that has found
    its route keeps it."""
    lr_decay_start: int = 0
    """With dqn.lr_decay_steps: environment steps (all copies) at dqn.lr before the decay
    begins, so the network learns at the full rate while the route is found and slows
    only afterwards (refused without dqn.lr_decay_steps)."""
    batch_size: int = 128
    """Minibatch size."""
    buffer_size: int = 100_000
    """Replay capacity (transitions)."""
    learning_starts: int = 1_000
    """Environment steps (all envs) before the first update."""
    train_freq: int = 4
    """Vector steps between updates."""
    gradient_steps: int = 1
    """Updates each time."""
    target_update: Literal["hard", "soft"] = "hard"
    """Copy the online network every target_update_interval updates, or Polyak-average with tau."""
    target_update_interval: int = 500
    """Updates between hard target copies."""
    tau: float = 0.005
    """Polyak coefficient of soft target updates."""
    huber_delta: float = 1.0
    """Threshold of the Huber loss."""
    grad_clip: float = 10.0
    """Gradient-norm clipping (0: none)."""
    n_envs: int = 8
    """Environments per run, stepped together."""
    n_step: int = 1
    """Environment moves per stored transition: n-step returns along each copy's own
    moves, relabelled over the automaton states with agent.counterfactual (1: one-step
    Double DQN). Above 1 it needs safety.enabled=false, agent.planning_sweeps=0, no
    bonus.kind rnd and no task.shaping."""
    return_bound: bool = False
    """Bound each Double DQN target from below by the return the episode earned after the
    transition, max(y, G) (optimality tightening's lower bound; relabelled moves get the
    return of the same moves in their automaton state; ε-moves none). A sound bound on Q*
    when the environment's moves are deterministic (the start may be random; refused on
    an exact model whose moves are not and on the noisy navigation world); needs no
    task.shaping, and with train.autoreset a train.max_episode_steps. The returns are
    written into the replay buffer when each episode ends."""
    elite_episodes: int = 0
    """With dqn.return_bound: keep the transitions (bounds included) of this many of the
    run's best episodes, by the return from their first move, outside the replay buffer,
    where they are never overwritten, and draw dqn.elite_fraction of every minibatch from
    them (0: off). A route found once by exploration keeps lifting its values until the
    greedy policy follows it (docs/deep.md, "Elite episodes")."""
    elite_fraction: float = 0.25
    """With dqn.elite_episodes: the share of each minibatch drawn from the elite episodes,
    in (0, 1) (rounded to whole transitions; refused without dqn.elite_episodes)."""
    prioritized: bool = False
    """Prioritized experience replay (proportional, Schaul et al. 2016): draw a
    transition with probability proportional to (|delta| + 1e-6)^dqn.priority_alpha,
    delta its latest Double DQN error, new transitions at the largest priority so far (at least 1),
    each loss weighted by its importance weight (docs/deep.md, "Prioritized replay");
    refused with learned safety values (safety.enabled)."""
    priority_alpha: float = 0.6
    """With dqn.prioritized: the exponent of the priorities, in (0, 1] (refused without
    dqn.prioritized)."""
    priority_beta: float = 0.4
    """With dqn.prioritized: the importance-sampling exponent at the start, in [0, 1];
    linear to 1 over dqn.priority_beta_steps (refused without dqn.prioritized)."""
    priority_beta_steps: int = 0
    """With dqn.prioritized: environment steps (all copies) over which the importance
    exponent goes from dqn.priority_beta to 1 (0: dqn.priority_beta throughout; refused
    without dqn.prioritized)."""
    ensemble: int = 1
    """K, the Q-networks of the run, each initialised on its own (1: one network). The
    run acts by their mean, the Double DQN targets are built from the mean of the
    members and of their target copies, and every member regresses to those targets
    (Ensemble DQN): the mean varies less between updates than one network, so a greedy
    policy flips less between two near-equal actions. Costs about K times the update
    time; in [1, 16]."""
    act_with: Literal["online", "target"] = "online"
    """The network the run acts by and is evaluated by (and, with bonus.kind rnd, the
    novelty value's): online, or target, the Polyak average of the online network's
    recent weights with dqn.target_update soft (its latest copy with hard), which changes
    more slowly, so the greedy policy flips less between near-equal actions."""
    device: Literal["cpu", "cuda", "auto"] = "cpu"
    """Torch device; auto uses a GPU when there is one."""

    def __post_init__(self) -> None:
        need(len(self.hidden) >= 1, "dqn.hidden", "needs at least one layer")
        for h in self.hidden:
            need(1 <= h <= 4096, "dqn.hidden", f"= {list(self.hidden)}: sizes must lie in [1, 4096]")
        need(0 < self.lr <= 1, "dqn.lr", f"= {self.lr} must lie in (0, 1]")
        need(self.lr_decay_steps >= 0, "dqn.lr_decay_steps", f"= {self.lr_decay_steps} must be 0 or more")
        need(
            self.lr_decay_steps == 0 or 0 < self.lr_end <= 1,
            "dqn.lr_end",
            f"= {self.lr_end} must lie in (0, 1] when dqn.lr_decay_steps is set",
        )
        need(self.lr_decay_start >= 0, "dqn.lr_decay_start", f"= {self.lr_decay_start} must be 0 or more")
        read_only_with(self, "lr_decay_steps", ("lr_end", "lr_decay_start"), "dqn")
        need(1 <= self.ensemble <= 16, "dqn.ensemble", f"= {self.ensemble} must lie in [1, 16]")
        need(self.batch_size >= 1, "dqn.batch_size", f"= {self.batch_size} must be at least 1")
        need(
            self.buffer_size >= self.batch_size,
            "dqn.buffer_size",
            f"= {self.buffer_size} must be at least dqn.batch_size",
        )
        need(self.learning_starts >= 0, "dqn.learning_starts", "must be 0 or more")
        need(self.train_freq >= 1, "dqn.train_freq", "must be at least 1")
        need(self.gradient_steps >= 1, "dqn.gradient_steps", "must be at least 1")
        need(self.target_update_interval >= 1, "dqn.target_update_interval", "must be at least 1")
        need(0 < self.tau <= 1, "dqn.tau", f"= {self.tau} must lie in (0, 1]")
        need(self.huber_delta > 0, "dqn.huber_delta", "must be positive")
        need(self.grad_clip >= 0, "dqn.grad_clip", "must be 0 or more")
        need(self.n_envs >= 1, "dqn.n_envs", f"= {self.n_envs} must be at least 1")
        need(1 <= self.n_step <= 100, "dqn.n_step", f"= {self.n_step} must lie in [1, 100]")
        need(0 < self.priority_alpha <= 1, "dqn.priority_alpha", f"= {self.priority_alpha} must lie in (0, 1]")
        need(0 <= self.priority_beta <= 1, "dqn.priority_beta", f"= {self.priority_beta} must lie in [0, 1]")
        need(
            self.priority_beta_steps >= 0, "dqn.priority_beta_steps", f"= {self.priority_beta_steps} must be 0 or more"
        )
        read_only_with(self, "prioritized", ("priority_alpha", "priority_beta", "priority_beta_steps"), "dqn")
        need(self.elite_episodes >= 0, "dqn.elite_episodes", f"= {self.elite_episodes} must be 0 or more")
        need(0 < self.elite_fraction < 1, "dqn.elite_fraction", f"= {self.elite_fraction} must lie in (0, 1)")
        read_only_with(self, "elite_episodes", ("elite_fraction",), "dqn")

    def check(self, c: Config) -> None:
        """Conflicts of n-step returns, prioritized replay, elite episodes and return
        bounds with the other parts (with agent.kind: dqn).
        """
        if c.agent.kind != "dqn":
            return
        if self.n_step > 1:
            for ok, what in (
                (not c.safety.enabled, "learned safety values (set safety.enabled=false)"),
                (c.agent.planning_sweeps == 0, "planning (set agent.planning_sweeps=0)"),
                (c.bonus.kind != "rnd", "the novelty bonus (bonus.kind: rnd)"),
                (not c.task.shaping, "shaping (set task.shaping=false)"),
            ):
                need(ok, "dqn.n_step", f"= {self.n_step}: n-step transitions do not work with {what}; use dqn.n_step=1")
        need(
            not (self.prioritized and c.safety.enabled),
            "dqn.prioritized",
            "= true: learned safety values fit their transition network on the minibatch, and a batch "
            "drawn by priority over-samples surprising outcomes (set safety.enabled=false or dqn.prioritized=false)",
        )
        need(
            self.elite_episodes == 0 or self.return_bound,
            "dqn.elite_episodes",
            f"= {self.elite_episodes}: elite episodes are ranked and replayed with their return bounds; "
            "set dqn.return_bound=true or dqn.elite_episodes=0",
        )
        if self.return_bound:
            need(
                not c.task.shaping,
                "dqn.return_bound",
                "= true: shaping rewards can be negative, so a return cut short is no lower bound "
                "(set task.shaping=false or dqn.return_bound=false)",
            )
            need(
                not (c.train.autoreset and c.train.max_episode_steps == 0),
                "dqn.return_bound",
                "= true: with train.autoreset the bounds are written when an episode ends; "
                "set train.max_episode_steps so that every episode does",
            )


@dataclass(frozen=True)
class PPOConfig:
    """PPO over the product (agent.kind: ppo; docs/ppo.md): a masked categorical policy
    over the environment's actions and the ε-actions (a squashed Gaussian for a Box
    environment action), clipped surrogate and GAE with the product's discount (Eq. 12).
    """

    n_envs: int = 16
    """Environment copies per run, stepped together."""
    rollout_steps: int = 128
    """Vector steps per copy between updates (a rollout holds rollout_steps x n_envs steps)."""
    epochs: int = 4
    """Passes over each rollout."""
    minibatch_size: int = 256
    """Steps per gradient step (at most rollout_steps x n_envs)."""
    lr: float = 3e-4
    """Adam learning rate of the policy and value networks."""
    clip: float = 0.2
    """Clipping range of the probability ratio, in (0, 1)."""
    gae_lambda: float = 0.95
    """GAE's lambda, in [0, 1]; the discount of each step is the product's (Eq. 12)."""
    entropy_coef: float = 0.01
    """Weight of the entropy bonus (0 or more)."""
    value_coef: float = 0.5
    """Weight of the value loss (positive)."""
    max_grad_norm: float = 0.5
    """Gradient-norm clipping (0: none)."""
    normalize_advantage: bool = True
    """Normalise the advantages of each minibatch to mean 0 and standard deviation 1."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of the policy network and, separately, of the value network (tanh)."""
    cross_features: bool = True
    """Feed both networks the products of every environment feature with every automaton
    feature beside the observation, so that each automaton state gets first-layer
    weights of its own (what the policy learned for one stage of the task does not
    steer the next; docs/ppo.md). False: the observation only, as Stable-Baselines3."""
    log_std_init: float = 0.0
    """Box environment actions: the initial log standard deviation of the Gaussian
    before squashing (a learned parameter per action dimension)."""
    state_heads: bool = False
    """One policy network and one value network per E-LDGBA state, each on the
    environment features only (at most 64 states), instead of one network over
    ``[features, automaton features]``: nothing learned for one stage of the task
    carries over to another (docs/ppo.md, "State heads"). ``cross_features`` is then
    not used."""
    value_gain: float = 1.0
    """Orthogonal gain of the value network's last layer at initialisation (1.0 as
    Stable-Baselines3), in (0, 10]. A small gain (0.01) starts V near 0: where values
    are small (rewards 1 - r_F = 0.1), the initial critic's random slope would
    otherwise be the advantage of the first updates and can make the policy of a
    stage deterministic before it finds a reward (docs/ppo.md, "Critic initial scale")."""
    automaton_starts: float = 0.0
    """Share of the training episodes' starts (and autoreset restarts) whose E-LDGBA
    state is drawn uniformly from the states reachable from the initial one (sinks and
    finished states left out) instead of the initial state, in [0, 1]; the start's
    label is read from there. Exploring starts over the automaton: every stage of the
    task is practised from every environment start, not only where the previous stage
    left the agent (docs/ppo.md, "Automaton starts"). The optimal policy of the
    discounted product is optimal from every product state, so this changes which
    states PPO learns on, not what is optimal; evaluation starts as the task does."""
    device: Literal["cpu", "cuda", "auto"] = "cpu"
    """Torch device; auto uses a GPU when there is one."""

    def __post_init__(self) -> None:
        need(self.n_envs >= 1, "ppo.n_envs", f"= {self.n_envs} must be at least 1")
        need(self.rollout_steps >= 1, "ppo.rollout_steps", f"= {self.rollout_steps} must be at least 1")
        need(self.epochs >= 1, "ppo.epochs", f"= {self.epochs} must be at least 1")
        need(self.minibatch_size >= 1, "ppo.minibatch_size", f"= {self.minibatch_size} must be at least 1")
        need(
            self.minibatch_size <= self.rollout_steps * self.n_envs,
            "ppo.minibatch_size",
            f"= {self.minibatch_size} is more than a rollout holds (ppo.rollout_steps x ppo.n_envs = "
            f"{self.rollout_steps * self.n_envs})",
        )
        need(0 < self.lr <= 1, "ppo.lr", f"= {self.lr} must lie in (0, 1]")
        need(0 < self.clip < 1, "ppo.clip", f"= {self.clip} must lie in (0, 1)")
        need(0 <= self.gae_lambda <= 1, "ppo.gae_lambda", f"= {self.gae_lambda} must lie in [0, 1]")
        need(self.entropy_coef >= 0, "ppo.entropy_coef", f"= {self.entropy_coef} must be 0 or more")
        need(self.value_coef > 0, "ppo.value_coef", f"= {self.value_coef} must be positive")
        need(self.max_grad_norm >= 0, "ppo.max_grad_norm", f"= {self.max_grad_norm} must be 0 or more")
        need(-5 <= self.log_std_init <= 2, "ppo.log_std_init", f"= {self.log_std_init} must lie in [-5, 2]")
        need(0 < self.value_gain <= 10, "ppo.value_gain", f"= {self.value_gain} must lie in (0, 10]")
        need(0 <= self.automaton_starts <= 1, "ppo.automaton_starts", f"= {self.automaton_starts} must lie in [0, 1]")
        need(len(self.hidden) >= 1, "ppo.hidden", "needs at least one layer")
        for h in self.hidden:
            need(1 <= h <= 4096, "ppo.hidden", f"= {list(self.hidden)}: sizes must lie in [1, 4096]")


@dataclass(frozen=True)
class QuantumConfig:
    """Quantum action selection (Algorithm 2); the noise level p follows the explore schedule."""

    method: Literal["exact", "circuit"] = "exact"
    """exact: outcome tables from the density matrix; circuit: one simulator shot per selection."""
    p_meas: float | None = None
    """Readout flip probability; None: equal to the scheduled gate noise p (the paper)."""
    resolution: float = 0.005
    """Scheduled noise levels are rounded to multiples of this (one exact table per level)."""

    def __post_init__(self) -> None:
        if self.p_meas is not None:
            need(0 <= self.p_meas <= 1, "quantum.p_meas", f"= {self.p_meas} must be a probability in [0, 1]")
        need(0 < self.resolution <= 1, "quantum.resolution", f"= {self.resolution} must lie in (0, 1]")


@dataclass(frozen=True)
class SafetyConfig:
    """Safety value functions (Eq. 17-21)."""

    enabled: bool = True
    """Use safety values in action selection (Eq. 25)."""
    beta: float = 1.0
    """Weight of the action safety value in argmax Q + beta Q_s (Eq. 25)."""
    mode: Literal["one_step", "eq20", "horizon"] = "one_step"
    """Tabular: Q_s is the probability that the next state is safe (docs/paper.md R2), Eq. 20 literally, or H-step."""
    horizon: int = 3
    """Tabular: H for mode horizon: probability of staying safe for H steps under the safest actions."""
    shield: float = 0.0
    """Tabular: environment actions whose estimated probability of a safe next state
    (Eq. 18's counts, current at every step) is below this are not selected, unless
    every available action is below it; untried pairs are allowed. 0: off (Eq. 25 as is).
    Applies to the greedy and the random branch of every selector."""
    shield_confidence: float = 0.0
    """Tabular, with safety.shield: block an action only when, at this one-sided
    confidence level in [0.5, 1), its probability of a safe next state is below the
    threshold (the Wilson upper bound from its tries is below safety.shield), so a move
    that slipped into danger in a few unlucky tries is tried again. 0: the point
    estimate (a single try can block a move for good)."""
    update: Literal["global", "local"] = "global"
    """Tabular: recompute all Q_s at each episode start (Algorithm 1) or the visited pair at each step."""
    noisy_labels: bool = False
    """Tabular: estimate the safety status by the running average of Eq. 21 instead of Eq. 17."""
    network_hidden: tuple[int, ...] = (64, 64)
    """Deep (dqn): hidden sizes of the safety and transition networks."""
    network_lr: float = 1e-3
    """Deep (dqn): Adam learning rate of the safety networks."""
    mixture_components: int = 3
    """Deep (dqn): Gaussian mixture components of the transition network on continuous states."""
    samples: int = 16
    """Deep (dqn): samples per Q_s estimate on continuous states."""
    refresh_interval: int = 200
    """Deep (dqn): updates between recomputations of the grid safety tables."""
    observed: bool = False
    """Deep (dqn), grids: a cell the run has entered gets its observed safety status
    (the running average of the statuses seen there: Eq. 17, or Eq. 21 under noisy
    labels) in place of the safety network's output; the network still answers for the
    cells never entered. Keeps ``Q_s`` from drifting where the network forgets cells the
    policy no longer visits (docs/deep.md, "Observed statuses")."""

    def __post_init__(self) -> None:
        need(self.beta >= 0, "safety.beta", f"= {self.beta} must be 0 or more")
        need(0.0 <= self.shield <= 1.0, "safety.shield", f"= {self.shield} must lie in [0, 1]")
        need(
            self.shield_confidence == 0.0 or 0.5 <= self.shield_confidence < 1.0,
            "safety.shield_confidence",
            f"= {self.shield_confidence} must be 0 (the estimate) or lie in [0.5, 1)",
        )
        need(
            self.shield_confidence == 0.0 or self.shield > 0.0,
            "safety.shield_confidence",
            f"= {self.shield_confidence} needs safety.shield above 0 (the shield is off)",
        )
        need(self.horizon >= 1, "safety.horizon", f"= {self.horizon} must be at least 1")
        need(0 < self.network_lr <= 1, "safety.network_lr", f"= {self.network_lr} must lie in (0, 1]")
        need(self.mixture_components >= 1, "safety.mixture_components", "must be at least 1")
        need(self.samples >= 1, "safety.samples", "must be at least 1")
        need(self.refresh_interval >= 1, "safety.refresh_interval", "must be at least 1")
        for h in self.network_hidden:
            need(1 <= h <= 4096, "safety.network_hidden", f"= {list(self.network_hidden)}: sizes must lie in [1, 4096]")


@dataclass(frozen=True)
class TrainConfig:
    """Budget, seeds and outputs."""

    runs: int = 5
    """Independent runs (seeds seed, seed+1, ...), stepped in lockstep."""
    episodes: int = 1000
    """Episodes per run."""
    steps_per_episode: int = 200
    """Product steps per episode (ε-moves included)."""
    seed: int = 0
    """Seed of the first run."""
    checkpoint_every: int = 0
    """Write a checkpoint every this many episodes (0: only on Ctrl-C and at the end)."""
    plots: bool = True
    """Write the PNG figures."""
    autoreset: bool = False
    """A run (tabular) or copy (dqn) whose episode ends early (a terminal step:
    task.on_accept or task.on_violation terminate, or max_episode_steps; dqn also an
    environment's time limit) starts a new one at once, within the same
    ``steps_per_episode`` block; every such episode goes to ``episodes.csv``. The budget
    is then ``episodes x steps_per_episode`` steps per run (dqn: times ``dqn.n_envs``
    env copies), as in benchmarks that count steps (the Reward Machines suite)."""
    max_episode_steps: int = 0
    """With train.autoreset: cut an episode after this many product steps (0: no limit)."""
    eval_every: int = 0
    """Evaluate the greedy policies every this many episodes (0: only at the end) into
    ``evaluations.csv``: exact satisfaction for environments with a model, Monte Carlo
    otherwise (not counted in the wall time)."""
    eval_episodes: int = 200
    """Monte Carlo episodes per periodic evaluation (environments without a model)."""
    tensorboard: bool = False
    """Log the metrics as TensorBoard scalars into ``<out>/tensorboard`` (needs the
    ``tensorboard`` package: ``pip install "deepqsq[tensorboard]"``)."""

    def __post_init__(self) -> None:
        need(self.runs >= 1, "train.runs", f"= {self.runs} must be at least 1")
        need(self.episodes >= 1, "train.episodes", f"= {self.episodes} must be at least 1")
        need(self.steps_per_episode >= 1, "train.steps_per_episode", f"= {self.steps_per_episode} must be at least 1")
        need(self.checkpoint_every >= 0, "train.checkpoint_every", f"= {self.checkpoint_every} must be 0 or more")
        need(self.eval_every >= 0, "train.eval_every", f"= {self.eval_every} must be 0 or more")
        need(self.max_episode_steps >= 0, "train.max_episode_steps", f"= {self.max_episode_steps} must be 0 or more")
        need(
            self.autoreset or not self.max_episode_steps,
            "train.max_episode_steps",
            f"= {self.max_episode_steps} cuts the episodes of train.autoreset; set train.autoreset=true",
        )
        need(self.eval_episodes >= 1, "train.eval_episodes", f"= {self.eval_episodes} must be at least 1")


@dataclass(frozen=True)
class BenchmarkConfig:
    """A peer benchmark's metric over the run's episodes (docs/reward_machines.md)."""

    metric: Literal["none", "rm"] = "none"
    """rm: the Reward Machines benchmark's normalised reward per step, computed from
    ``episodes.csv`` (needs train.autoreset and a task of the registry's office, craft or
    water suite) into ``normalized.csv`` and the summary (``normalized_reward``,
    ``steps_to_normalized``)."""
    optimal: Literal["exact", "published", "best"] = "exact"
    """The optimal reward per step divided by: computed exactly for our task (a plant
    fails unpaid; needs an exact model), the published constant (which pays a plant in
    the Office; Office and Craft), or best: the best reward per step of any episode of
    the directory's runs (what the published Water export divides by, over its agents;
    the Water world has no model)."""

    def check(self, c: Config) -> None:
        """Conflicts: the Reward Machines metric reads the episode log of a suite's task."""
        if self.metric != "rm":
            return
        need(
            c.train.autoreset,
            "benchmark.metric",
            "= rm reads the episode log of train.autoreset; set train.autoreset=true",
        )
        suite = (c.task.name or "").split("/")[0]
        need(
            suite in ("office", "craft", "water"),
            "benchmark.metric",
            f"= rm needs a task of the registry's office, craft or water suite (task.name), not {c.task.name!r}",
        )
        need(
            suite != "water" or self.optimal == "best",
            "benchmark.optimal",
            f"= {self.optimal}: the Water world has no model and no published constant; set benchmark.optimal=best",
        )
        need(
            suite == "water" or self.optimal != "best",
            "benchmark.optimal",
            "= best is the Water world's normalisation; Office and Craft take exact or published",
        )


@dataclass(frozen=True)
class Config:
    """A training run."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """The environment."""
    task: TaskConfig = field(default_factory=TaskConfig)
    """The task."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    """The learner."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """Double DQN (agent.kind: dqn)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO (agent.kind: ppo)."""
    explore: ExploreConfig = field(default_factory=ExploreConfig)
    """The action selector."""
    bonus: BonusConfig = field(default_factory=BonusConfig)
    """The exploration bonus."""
    quantum: QuantumConfig = field(default_factory=QuantumConfig)
    """Quantum action selection (explore.kind: quantum)."""
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    """Safety values."""
    train: TrainConfig = field(default_factory=TrainConfig)
    """Budget and outputs."""
    benchmark: BenchmarkConfig = field(default_factory=BenchmarkConfig)
    """A peer benchmark's metric."""

    def __post_init__(self) -> None:
        for f in fields(self):
            check = getattr(getattr(self, f.name), "check", None)
            if check is not None:
                check(self)
        for kinds, keys in READ_BY.items():
            if self.agent.kind in kinds.split():
                continue
            for section, key, why in keys:
                value = getattr(getattr(self, section), key)
                default = getattr(type(getattr(self, section))(), key)
                if value != default:
                    shown = str(list(value)) if isinstance(value, tuple) else str(value)
                    raise ConfigError(
                        f"{section}.{key} = {shown} is not used by agent.kind: {self.agent.kind} ({why}); "
                        f"it applies to agent.kind: {' or '.join(kinds.split())}"
                    )


READ_BY: dict[str, tuple[tuple[str, str, str], ...]] = {
    "tabular": (
        ("agent", "learning_rate", "the network learns with its own lr"),
        ("agent", "alpha", "the network learns with its own lr"),
        ("agent", "epsilon_actions", "the network learns ε-actions like the others"),
        ("agent", "q_init", "the network starts from its random initialisation"),
        ("safety", "mode", "learned safety values are one-step (Eq. 22-23)"),
        ("safety", "horizon", "learned safety values are one-step (Eq. 22-23)"),
        ("safety", "update", "learned safety values are updated with every minibatch"),
        ("safety", "shield", "the deep runners rank actions by Q + beta Q_s only"),
        ("safety", "shield_confidence", "the deep runners have no shield"),
        ("safety", "noisy_labels", "learned safety values read the labels the environment reports"),
    ),
    "dqn ppo": (
        ("safety", "network_hidden", "tabular safety values come from transition counts"),
        ("safety", "network_lr", "tabular safety values come from transition counts"),
        ("safety", "mixture_components", "tabular safety values come from transition counts"),
        ("safety", "samples", "tabular safety values come from transition counts"),
        ("safety", "refresh_interval", "tabular safety values come from transition counts"),
        ("safety", "observed", "tabular safety values already use the observed statuses (Eq. 17)"),
    ),
    "tabular dqn": (
        ("agent", "counterfactual", "PPO learns on-policy from the steps it takes; relabelled steps are off-policy"),
        ("agent", "planning_sweeps", "PPO plans nothing"),
        ("explore", "kind", "PPO samples its own policy (ppo.entropy_coef keeps it exploring)"),
        ("explore", "schedule", "PPO samples its own policy"),
        ("explore", "start", "PPO samples its own policy"),
        ("explore", "end", "PPO samples its own policy"),
        ("explore", "decay_episodes", "PPO samples its own policy"),
        ("benchmark", "metric", "the Reward Machines metric counts the steps of agent.kind: tabular or dqn"),
    ),
}
"""Keys of shared sections that only some ``agent.kind`` read (the dictionary key: those
kinds, separated by spaces), with the reason the others do not: set to anything but the
default for another kind, they are refused. Whole sections of a part that is not
selected (``dqn`` with the tabular agent, ``quantum`` without ``explore.kind: quantum``)
are not read and not refused, so that a comparison can switch parts on one base file."""
