"""Stage 1: one policy per task, trained as a contextual bandit with DDPG + CEM.

One loop, in this order, each iteration:
  1. draw ``rollout_batch`` reset seeds (a deterministic function of the run seed and the
     episode index), render their initial images here, and let the learner act (random warm-up,
     then actor + CEM + scheduled noise);
  2. execute the actions in the worker pool (each worker resets the same seed: same scene);
  3. score the episodes with the reward model (video classifier, image classifier or the success
     predicate), store them in the replay buffer (uint8 images), and take one gradient step per
     episode once the buffer holds a batch;
  4. every ``eval_every`` episodes, evaluate the deterministic policy on fixed held-out test seeds
     (success predicate and reward), score it on separate validation seeds with the reward model
     alone and keep the checkpoint that scores best there (``selected.pt``: model selection that
     needs no success predicate), keep the checkpoint best by the test predicate (``best.pt``: an
     optimistic figure, for diagnosis), and write the last checkpoint + replay buffer so an
     interrupted run resumes exactly where it stopped.

With ``oracle_explore`` set (an ablation), a fraction of the exploring episodes in step 1 act the
task's oracle instead (``oracle_exploration``).

With ``refine`` set (video reward only), every ``refine.every`` episodes the classifier is also
fine-tuned with the newest stored episodes as negatives of the task's class (VICE-style, see
``rewards.robot_negatives``) and every stored reward is rescored, so the reward keeps up with
what the policy does and the critic never fits stale rewards.

With ``forces_reward_transform`` apart from ``reward_transform`` (by default, for a classifier
reward: p in the goal stage, log p in the forces stage), the forces stage scores on its own
transform: at the switch the stored rewards are converted to it, and every evaluation (so the
choice of ``selected.pt``) scores on it from the start, one scale over the whole run.
"""
from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields as dataclass_fields, replace
from pathlib import Path

import numpy as np

from ..provenance import code_version
from ..rewards.reward import CLASSIFIER_REWARDS
from ..rewards.robot_negatives import RefineConfig
from ..trajectory import DOF, TrajectoryModel
from .ddpg import STAGE1_ACTION_COST, STAGE1_GRIPPER_COST, STAGE1_WORKSPACE_COST, DDPGCEM, DDPGConfig

EVAL_SEED_BASE = 1_000_000  # test scenes never overlap training scenes (train seeds are below this)
VALIDATION_SEED_BASE = 2_000_000  # validation scenes (checkpoint selection) overlap neither
CHECKPOINTS = ("selected", "best", "last")
STAGE1_EPISODES = 1000  # the budget of the measured stage-1 runs (benchmarks/results/single_task.json)
# The video reward's default since session 37: the geometric mean of the shipped classifier (front camera) and
# builtin-corner (a camera at the table's front-left corner), each scoring its own camera's view, with a quarter
# of DDPGConfig's exploration noise on the forces. Measured over 38 seed pairs on the 8 Table I tasks against the
# front camera alone at the full force noise (the row `video_front`): +0.065 by our predicates (sign test
# p = 0.02), +0.129 by the reference's, +0.091 for the checkpoint the reward selects (docs/stage1-findings.md).
STAGE1_CLASSIFIERS = ("builtin", "builtin-corner")
STAGE1_FORCE_NOISE = 0.05  # with the classifier rewards; the success reward keeps DDPGConfig's (measured there)


def stage1_ddpg_config(episodes: int = STAGE1_EPISODES, reward: str = "video", **fields) -> DDPGConfig:
    """The learner of stage 1's measured runs, for a run of ``episodes`` episodes on ``reward``.

    150 random warm-up episodes, exploration noise decaying over the whole run, batch 32, the gripper
    cost, and for the classifier rewards only the action cost, the workspace cost and a quarter of the
    force noise. The workspace cost keeps the plan where the executor can follow it (a classifier pays
    for plans that dive under the table or run past the workspace's face); the small action cost keeps it
    off the bounds inside the workspace without shortening the motions the tasks need (42's 10 cm carry,
    which the action cost of sessions 14-48, 0.2, cut short). A 0/1 success reward
    gives the critic no slope to set against it, and the cost then shrinks the motion to nothing (42,
    104, 105 fell to 0.00). The full force noise cut a classifier's reward about fivefold at every carry
    length on 42 (session 31), so the critic learnt from spoilt episodes. ``fields`` override any
    DDPGConfig field. `c2r train single`, the benchmark and the demo all start here, so the README's
    figures are what the command's defaults give.
    """
    base = {"warmup_episodes": 150, "noise_decay_episodes": episodes, "batch_size": 32,
            "action_cost": STAGE1_ACTION_COST if reward in CLASSIFIER_REWARDS else 0.0,
            "gripper_cost": STAGE1_GRIPPER_COST}
    if reward in CLASSIFIER_REWARDS:
        base["force_noise_scale"] = STAGE1_FORCE_NOISE
        base["workspace_cost"] = STAGE1_WORKSPACE_COST
    return DDPGConfig.from_dict({**base, **fields})


@dataclass
class SingleTaskConfig:
    task: int = 93
    reward: str = "video"  # "video", "image" or "success"
    classifier: str | list[str] | None = None  # checkpoint for the video / image reward; a list of 2+:
    # an ensemble whose task-class probabilities are combined by ``ensemble_combine``
    ensemble_combine: str = "geomean"  # "geomean", "min" or "mean" (only with several classifiers)
    reward_transform: str | None = None  # "prob", "sigmoid" (the reference's sigmoid(174 p - 2)) or "log";
    # None: "log" with refinement (the refined classifier is confident either way), else "prob"
    forces_reward_transform: str | None = None  # the transform from the forces stage on. None: "log" when
    # reward_transform is None too, the reward a classifier, not refined, and both stages run (the default
    # since session 26: p then log p, 0.65 / 0.69 against p's 0.53 / 0.67 over 32 paired runs); else
    # reward_transform's.
    # At the switch the stored rewards are re-expressed in it (rewards.reward.convert_rewards); evaluations
    # and checkpoint selection use it throughout, so the two stages' figures compare. Why: p found the
    # goal on more seeds in the goal stage, log p held the motion steadier in the forces stage (session 24).
    episodes: int = STAGE1_EPISODES
    seed: int = 0
    rollout_batch: int = 8
    updates_per_episode: float = 2.0  # learner updates per training episode. The benchmark's rows before
    # session 10 ran 0.5; 2 learnt task 40 (0.00 -> 0.80, three seeds) at about 1.9x the wall time
    eval_every: int = 250
    eval_episodes: int = 20
    select_episodes: int = 20  # validation scenes scored by the reward model at each evaluation, to
    # pick selected.pt (0: off). Why: the policy often peaks and then drifts along a plateau of the
    # reward (measured on 40, 86 and 87), and the reward itself can tell the better checkpoint.
    checkpoint_every: int = 250
    workers: int = 2
    render_every: int = 3  # frames for the video reward: initial + every 3rd step (18)
    use_cem: bool = True
    goal_only: bool = False  # H1: goal only, forces fixed at zero
    goal_stage: float = 0.5  # fraction of episodes acting goal-only before forces join (the reference's
    # two stages); the forces stage starts from the goal stage's networks. Ignored with goal_only.
    torch_threads: int = 1  # the simulation workers use the other cores
    replay_max_bytes: int = 2 * 1024**3
    ddpg: DDPGConfig | None = None  # None: stage1_ddpg_config(episodes, reward), the measured learner
    refine: RefineConfig | None = None  # robot-domain negatives for the video classifier (off: None)
    robot_look: str = "robot"  # "hand": every frame (policy image and reward video) shows the
    # demonstrator's hand in the robot's place (sim.world.SimConfig.robot_look)
    oracle_explore: float = 0.0  # ablation that uses task knowledge (not the paper's method): this fraction
    # of the exploring episodes, in both stages and in warm-up, acts the task's oracle (its motion script
    # as goal + forces, the demonstrators' motion in robot space) with its goal perturbed by
    # ``oracle_noise``, instead of the learner's action; the reward still scores it. Why: it tells an
    # exploration limit from a reward limit. A learner shown the oracle that keeps it was limited by
    # exploration; one that leaves it was not. On 42, 104 and 105 (0.1, session 20) it left it for motions
    # the reward pays as much or more, or that cost less (docs/stage1-findings.md).
    oracle_noise: float = 0.05  # std of the oracle's goal perturbation, a fraction of each goal dimension's half range (--oracle-noise)

    def __post_init__(self) -> None:
        if self.ddpg is None:
            self.ddpg = stage1_ddpg_config(self.episodes, self.reward)
        goal_given = self.reward_transform is not None
        if self.reward_transform is None:  # resolved here, so the saved config says what was used
            self.reward_transform = default_goal_transform(self.refine)
        if self.forces_reward_transform is None:
            self.forces_reward_transform = self.reward_transform if goal_given else default_forces_transform(self)
        if self.forces_reward_transform != self.reward_transform:
            from ..rewards.reward import REWARD_TRANSFORMS

            if self.forces_reward_transform not in REWARD_TRANSFORMS:
                raise ValueError(f"forces_reward_transform must be one of {REWARD_TRANSFORMS}, "
                                 f"got {self.forces_reward_transform!r}")
            if self.reward not in CLASSIFIER_REWARDS:
                raise ValueError(f"a forces-stage reward transform needs a classifier reward, not --reward {self.reward}")
            if self.goal_only or self.goal_stage == 0:
                raise ValueError("a forces-stage reward transform needs both stages (not --goal-only, --goal-stage > 0)")
            if self.reward_transform == "sigmoid":
                raise ValueError("the goal stage's transform cannot be sigmoid when the forces stage's differs: the "
                                 "sigmoid saturates, so its stored rewards cannot be converted; use prob or log")
        if not (np.isfinite(self.updates_per_episode) and self.updates_per_episode > 0):
            raise ValueError(f"updates_per_episode must be a finite number > 0, got {self.updates_per_episode}")
        if not 0.0 <= self.goal_stage <= 1.0:  # also rejects NaN
            raise ValueError(f"goal_stage (--goal-stage) is a fraction of the episodes in [0, 1], got {self.goal_stage}")
        if not 0.0 <= self.oracle_explore <= 1.0:
            raise ValueError(f"oracle_explore (--oracle-explore) is a fraction of the episodes in [0, 1], got {self.oracle_explore}")
        if not (np.isfinite(self.oracle_noise) and self.oracle_noise >= 0):
            raise ValueError(f"oracle_noise (--oracle-noise) must be a finite number >= 0, got {self.oracle_noise}")
        if self.oracle_explore and self.ddpg.steps != TrajectoryModel().steps:  # the oracle is fitted at the default
            raise ValueError(f"oracle_explore needs the default trajectory steps ({TrajectoryModel().steps}), "
                             f"got steps={self.ddpg.steps}")

    def transform_of(self, stage: str) -> str:
        """The reward transform a stage ("goal" or "forces") scores on."""
        return self.forces_reward_transform if stage == "forces" else self.reward_transform

    def to_dict(self) -> dict:
        d = asdict(self)
        d["ddpg"] = self.ddpg.to_dict()
        d["refine"] = self.refine.to_dict() if self.refine is not None else None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SingleTaskConfig":
        d = dict(d)
        unknown = sorted(set(d) - {f.name for f in dataclass_fields(cls)})
        if unknown:
            raise ValueError(f"unknown SingleTaskConfig field(s) {unknown}: this run was saved by another version of "
                             "concept2robot, one with these settings; load it with that version")
        if "forces_reward_transform" not in d:  # saved before session 25: one transform in both stages
            d["forces_reward_transform"] = d.get("reward_transform") or default_goal_transform(d.get("refine"))
        d["ddpg"] = DDPGConfig.from_dict(d.get("ddpg", {}))
        d["refine"] = RefineConfig.from_dict(d["refine"]) if d.get("refine") else None
        return cls(**d)


def default_goal_transform(refine) -> str:
    """The goal stage's transform when none is given: log with refinement (the refined classifier is
    confident either way), else p."""
    return "log" if refine else "prob"


def default_forces_transform(cfg: SingleTaskConfig) -> str:
    """The forces stage's transform when neither transform is given: log p after the goal stage's p for a
    classifier reward over two stages (session 25's rule: +0.12 by our predicates and +0.02 by the
    reference's over 32 paired seeds, docs/stage1-findings.md); otherwise the goal stage's own."""
    two_stages = not cfg.goal_only and 0.0 < cfg.goal_stage < 1.0
    if cfg.reward in CLASSIFIER_REWARDS and cfg.refine is None and two_stages:
        return "log"
    return cfg.reward_transform


def set_scoring(reward_model, transform: str) -> str | None:
    """Makes a classifier reward score under ``transform``; returns the one it had (None for a reward
    without a transform, such as the success predicate, which is left alone)."""
    if reward_model is None or not hasattr(reward_model, "transform"):
        return None
    saved, reward_model.transform = reward_model.transform, transform
    return saved


@contextmanager
def scoring_under(reward_model, transform: str):
    """The reward model scores under ``transform`` inside the block, and under its own again after."""
    saved = set_scoring(reward_model, transform)
    try:
        yield reward_model
    finally:
        if saved is not None:
            set_scoring(reward_model, saved)


def train_seed(run_seed: int, episode: int) -> int:
    return int(np.random.default_rng([run_seed, episode, 17]).integers(0, EVAL_SEED_BASE))


def build_learner(cfg: SingleTaskConfig, stage: str, language=None) -> DDPGCEM:
    """The learner of a stage: "goal" acts with forces fixed at zero, "forces" with all 350 numbers."""
    return DDPGCEM(replace(cfg.ddpg, goal_only=cfg.goal_only or stage == "goal"), language=language)


def make_reward_model(cfg: SingleTaskConfig):
    """None means the success predicate (read from the record); else a RewardModel."""
    if cfg.reward == "success":
        return None
    if cfg.reward in CLASSIFIER_REWARDS:
        if not cfg.classifier:
            raise ValueError(f"--reward {cfg.reward} needs --classifier CKPT (train one with `c2r classifier train`, "
                             "or `--classifier builtin`: the shipped one, which knows all 80 tasks)")
        from ..rewards.reward import make_reward
        from ..rewards.training import check_knows_task, check_look_fits

        for ckpt in [cfg.classifier] if isinstance(cfg.classifier, (str, os.PathLike)) else cfg.classifier:
            check_knows_task(ckpt, cfg.task)
            check_look_fits(ckpt, cfg.robot_look)
        return make_reward(cfg.reward, ckpt=cfg.classifier, transform=cfg.reward_transform,
                           combine=cfg.ensemble_combine)  # combine is read only by an ensemble
    raise ValueError(f"unknown reward {cfg.reward!r}; use video, image or success")


class InitialScenes:
    """Renders the initial image of (task, seed) in this process, as the workers will see it."""

    def __init__(self, task: int, robot_look: str = "robot"):
        from ..sim.world import SimConfig, World
        from ..tasks.registry import get_task
        from ..tasks.runtime import TaskInstance

        self.world = World(SimConfig(robot_look=robot_look))
        self.instance = TaskInstance(get_task(task), self.world)

    def images(self, seeds: list[int]) -> np.ndarray:
        out = []
        for s in seeds:
            self.instance.reset(s)
            out.append(self.world.render())
        return np.stack(out)

    def workspace_box(self, seeds: list[int]) -> np.ndarray:
        """The executor's workspace box (2, 3: low, high, m) relative to the start grasp point, over these
        scenes' starts (their union, so it prices no plan that one of them could execute): the box of
        DDPGConfig.workspace_cost. Starts move with the objects' placements, a few cm within a task."""
        from ..sim.executor import WORKSPACE

        starts = []
        for s in seeds:
            self.instance.reset(s)
            starts.append(self.world.ee_state()[0])
        starts = np.array(starts)
        return np.stack([WORKSPACE[:, 0] - starts.max(0), WORKSPACE[:, 1] - starts.min(0)])

    def oracle_actions(self, seeds: list[int]) -> np.ndarray:
        """The task's oracle action (goal + forces, within the full action space's bounds) per seed."""
        return np.stack([self.instance.oracle(self.instance.reset(s)) for s in seeds]).astype(np.float32)

    def close(self) -> None:
        self.world.close()


def object_outcomes(record) -> dict:
    """What an episode did to each tracked object: {name: {displacement [x, y, z] m, max_rise m (its
    highest point above where it started: a drag that lifts shows here, not in the displacement),
    held_at_end}}."""
    from ..tasks import predicates as P

    return {name: {"displacement": [round(float(v), 4) for v in P.displacement(record, name)],
                   "max_rise": round(P.max_height_gain(record, name), 4),
                   "held_at_end": P.held_at_end(record, name)} for name in record.object_names}


def evaluate_policy(learner: DDPGCEM, task: int, episodes: int, pool, scenes: InitialScenes,
                    use_cem: bool = True, reward_model=None, seed_base: int = EVAL_SEED_BASE,
                    per_episode: bool = False) -> dict:
    """Success rate (and mean reward) of the deterministic policy on fixed held-out seeds.

    ``per_episode``: also return ``per_episode`` = {seeds, success, reference_success, reward (lists),
    objects (per episode: each tracked object's displacement and highest rise in m and whether it is
    held at the end),
    actions (E, A) array}, for scene-by-scene comparisons of two policies or two ways of acting on the
    same scenes, and to see how a policy fails (which way it moved what).

    CEM samples from the learner's generator; a fixed one here makes an evaluation repeatable
    (the best checkpoint reproduces its score) and leaves the training stream untouched.
    """
    from ..envs.bandit import score_records
    from ..envs.pool import Job
    from ..tasks.registry import get_task

    instruction = get_task(task).template
    seeds = [seed_base + i for i in range(episodes)]
    successes, reference, rewards, blowups, taken, objects = [], [], [], 0, [], []
    train_rng, learner.rng = learner.rng, np.random.default_rng([seed_base, 4242])
    try:
        for start in range(0, episodes, 16):
            chunk = seeds[start:start + 16]
            images = scenes.images(chunk)
            actions = learner.act(images, [instruction] * len(chunk), explore=False, use_cem=use_cem)
            taken.append(actions)
            results = pool.run([Job(task, s, a, keep_frames=reward_model is not None) for s, a in zip(chunk, actions)])
            successes += [r.success for r in results]
            reference += [r.record.extras.get("reference_success") for r in results]
            blowups += sum(r.record.failed for r in results)
            rewards += list(score_records(reward_model, [r.record for r in results]))
            if per_episode:
                objects += [object_outcomes(r.record) for r in results]
    finally:
        learner.rng = train_rng
    has_reference = all(x is not None for x in reference)
    res = {"success_rate": float(np.mean(successes)), "reward_mean": float(np.mean(rewards)),
           "episodes": episodes, "blowups": int(blowups),
           # the reference implementation's looser predicate (Table I tasks only), for comparison with the paper
           "reference_success_rate": float(np.mean(reference)) if has_reference else None}
    if per_episode:
        res["per_episode"] = {"seeds": seeds, "success": [bool(x) for x in successes],
                              "reference_success": reference if has_reference else None,
                              "reward": [float(x) for x in rewards], "objects": objects,
                              "actions": np.concatenate(taken)}
    return res


def oracle_exploration(cfg: SingleTaskConfig, scenes: InitialScenes, seeds: list[int], actions: np.ndarray,
                       episode: int) -> tuple[np.ndarray, np.ndarray]:
    """Replace a fraction ``cfg.oracle_explore`` of a batch's actions by the oracle's, goal perturbed.

    The picks and the noise are a function of the run seed and the batch's first episode, so a
    resumed run acts as an uninterrupted one. Returns (actions, which came from the oracle).
    """
    rng = np.random.default_rng([cfg.seed, episode, 23])
    pick = rng.random(len(seeds)) < cfg.oracle_explore
    if not pick.any():
        return actions, pick
    low, high = scenes.instance.model.action_low_high()
    oracle = scenes.oracle_actions([s for s, p in zip(seeds, pick) if p])
    oracle[:, :DOF] += rng.standard_normal((len(oracle), DOF)) * cfg.oracle_noise * (high - low)[:DOF] / 2
    actions = actions.copy()
    actions[pick] = np.clip(oracle, low, high)
    return actions, pick


def train_single(cfg: SingleTaskConfig, out: str | os.PathLike, progress: bool = True) -> dict:
    import torch
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    from ..envs.bandit import score_records
    from ..envs.pool import EpisodePool, Job
    from ..tasks.registry import get_task
    from .replay import ReplayBuffer

    out = Path(out)
    started_code = code_version()  # now: the checkout may change while the run goes on
    out.mkdir(parents=True, exist_ok=True)
    spec = get_task(cfg.task)
    cfg.ddpg.goal_only = cfg.goal_only
    cfg.ddpg.use_cem = cfg.use_cem
    cfg_path = out / "config.json"
    last_path, best_path, replay_path = out / "last.pt", out / "best.pt", out / "replay.npz"
    selected_path = out / "selected.pt"
    clips_path = out / "clips.npz"
    if cfg_path.exists():
        saved = SingleTaskConfig.from_dict(json.loads(cfg_path.read_text())).to_dict()  # fields added since: defaults
        mine = cfg.to_dict()
        for d in (saved, mine):  # the budget may grow on resume; the noise then decays over the new one
            d["ddpg"] = {k: v for k, v in d["ddpg"].items() if k != "noise_decay_episodes"}
        diff = {k for k in mine if k not in ("episodes", "workers") and saved.get(k) != mine[k]}
        if diff:
            raise ValueError(f"{out} holds a run with a different config ({sorted(diff)}); use another --out "
                             "or the same options to resume it")
    cfg_path.write_text(json.dumps(cfg.to_dict(), indent=1))

    torch.set_num_threads(max(1, cfg.torch_threads))
    reward_model = make_reward_model(cfg)
    switch_at = cfg.episodes * cfg.goal_stage if not cfg.goal_only else float("inf")
    replay = ReplayBuffer(capacity=cfg.ddpg.replay_capacity, max_bytes=cfg.replay_max_bytes,
                          action_dim=7 + 7 * cfg.ddpg.steps, instructions=[spec.template])
    refiner = None
    if cfg.refine is not None:
        from ..rewards.reward import VideoClassifierReward
        from ..rewards.robot_negatives import ClassifierRefiner

        if not isinstance(reward_model, VideoClassifierReward):
            raise ValueError("refine (robot-domain negatives) needs one video or image classifier reward, "
                             f"not --reward {cfg.reward} with {cfg.classifier!r}")
        refiner = ClassifierRefiner(reward_model, cfg.refine, capacity=replay.capacity, seed=cfg.seed)
    state = {"episode": 0, "best_success": -1.0, "curve": [], "cpu_seconds": 0.0, "wall_seconds": 0.0,
             "stage": "goal" if switch_at > 0 else "forces", "selected": None}
    if last_path.exists():
        ckpt = torch.load(last_path, map_location="cpu", weights_only=False)
        state = ckpt["state"]
        # runs from before the total was kept: their last leg's figure
        state.setdefault("wall_seconds", state["curve"][-1]["wall_s"] if state["curve"] else 0.0)
        learner = build_learner(cfg, state["stage"])
        learner.load_state_dict(ckpt["learner"])
        if replay_path.exists():
            replay = ReplayBuffer.load(replay_path)
        if refiner is not None:
            from ..rewards.robot_negatives import ClipStore

            refiner.load_state_dict(ckpt["refiner"])
            if clips_path.exists():
                refiner.store = ClipStore.load(clips_path)
        print(f"resuming {out} at episode {state['episode']} ({state['stage']} stage)")
    else:
        learner = build_learner(cfg, state["stage"])
    set_scoring(reward_model, cfg.transform_of(state["stage"]))
    update_rng = np.random.default_rng([cfg.seed, state["episode"], 5])
    tb = SummaryWriter(str(out / "tb"))
    scenes = InitialScenes(cfg.task, cfg.robot_look)
    workspace = scenes.workspace_box([train_seed(cfg.seed, i) for i in range(32)]) if cfg.ddpg.workspace_cost else None
    learner.set_workspace(workspace)
    bar = tqdm(total=cfg.episodes, initial=state["episode"], unit="ep", desc=f"task {cfg.task} ({cfg.reward}{', refined' if refiner is not None else ''})",
               disable=not progress)
    clock = {"cpu": time.process_time(), "wall": time.perf_counter(), "workers": 0.0}

    def add_time(pool: EpisodePool) -> None:
        """Add the time since the last call to the run's totals: this process's processor time plus
        the simulation workers' (pool.worker_cpu_seconds), and the wall clock."""
        now = {"cpu": time.process_time(), "wall": time.perf_counter(), "workers": pool.worker_cpu_seconds}
        state["cpu_seconds"] += now["cpu"] - clock["cpu"] + now["workers"] - clock["workers"]
        state["wall_seconds"] += now["wall"] - clock["wall"]
        clock.update(now)

    updates_owed = 0.0
    last_losses: dict = {}

    def save(path: Path) -> None:
        tmp = path.with_suffix(".tmp")
        extra = {"refiner": refiner.state_dict()} if refiner is not None else {}
        torch.save({"learner": learner.state_dict(), "state": state, "config": cfg.to_dict(),
                    "task": cfg.task, "instruction": spec.template, **extra}, tmp)
        os.replace(tmp, path)

    from ..rewards.reward import reward_views

    with EpisodePool(workers=cfg.workers, render_every=cfg.render_every if reward_model is not None else 0,
                     goal_only=cfg.ddpg.goal_only, robot_look=cfg.robot_look,
                     views=reward_views(reward_model) if reward_model is not None else ()) as pool:
        while state["episode"] < cfg.episodes:
            if state["stage"] == "goal" and state["episode"] >= switch_at:
                forces = build_learner(cfg, "forces", language=learner.language)
                forces.load_networks(learner.state_dict())
                forces.set_workspace(workspace)
                if cfg.ddpg.goal_anchor:
                    forces.set_goal_anchor(learner.actor.state_dict())
                forces.episodes, forces.critic_steps = learner.episodes, learner.critic_steps
                learner, state["stage"] = forces, "forces"
                if cfg.forces_reward_transform != cfg.reward_transform:
                    from ..rewards.reward import convert_rewards

                    replay.set_rewards(convert_rewards(replay.rewards, cfg.reward_transform,
                                                       cfg.forces_reward_transform, reward_model.num_classes))
                    set_scoring(reward_model, cfg.forces_reward_transform)
            n = min(cfg.rollout_batch, cfg.episodes - state["episode"])
            seeds = [train_seed(cfg.seed, state["episode"] + i) for i in range(n)]
            images = scenes.images(seeds)
            actions = learner.act(images, [spec.template] * n, explore=True)
            from_oracle = np.zeros(n, bool)
            if cfg.oracle_explore:
                actions, from_oracle = oracle_exploration(cfg, scenes, seeds, actions, state["episode"])
            results = pool.run([Job(cfg.task, s, a, keep_frames=reward_model is not None)
                                for s, a in zip(seeds, actions)])
            records = [r.record for r in results]
            rewards = score_records(reward_model, records)
            successes = np.array([r.success for r in results])
            finite = np.isfinite(rewards)
            if finite.any():
                replay.add_batch(images[finite], [spec.template] * int(finite.sum()), actions[finite],
                                 rewards[finite], successes[finite])
                if refiner is not None:
                    for rec in (rec for rec, ok in zip(records, finite) if ok):
                        refiner.store.add(None if rec.failed else rec.video(reward_model.view), cfg.task)
            state["episode"] += n
            bar.update(n)
            ep = state["episode"]
            tb.add_scalar("train/reward", float(np.mean(rewards[finite])) if finite.any() else 0.0, ep)
            tb.add_scalar("train/success", float(successes.mean()), ep)
            tb.add_scalar("train/noise_sigma", learner.noise_sigma(), ep)
            if from_oracle.any():
                state["oracle_episodes"] = state.get("oracle_episodes", 0) + int(from_oracle.sum())
                tb.add_scalar("train/oracle_reward", float(np.nanmean(rewards[from_oracle])), ep)
                tb.add_scalar("train/oracle_success", float(successes[from_oracle].mean()), ep)
            if refiner is not None and ep >= cfg.refine.start and ep % cfg.refine.every < n:
                for k, v in refiner.refine().items():
                    tb.add_scalar(k, v, ep)
                replay.set_rewards(refiner.rescore())
            if len(replay) >= cfg.ddpg.batch_size and not learner.in_warmup:
                updates_owed += n * cfg.updates_per_episode
                while updates_owed >= 1:
                    last_losses = learner.update(replay.sample(cfg.ddpg.batch_size, update_rng))
                    updates_owed -= 1
                for k, v in last_losses.items():
                    tb.add_scalar(f"loss/{k}", v, ep)
            if ep % cfg.eval_every < n or ep >= cfg.episodes:
                with scoring_under(reward_model, cfg.forces_reward_transform):  # one scale over both stages
                    ev = evaluate_policy(learner, cfg.task, cfg.eval_episodes, pool, scenes, cfg.use_cem, reward_model)
                    if cfg.select_episodes:
                        val = evaluate_policy(learner, cfg.task, cfg.select_episodes, pool, scenes, cfg.use_cem,
                                              reward_model, seed_base=VALIDATION_SEED_BASE)
                        ev["validation_reward"] = val["reward_mean"]
                # over every leg of a resumed run (the work after the last checkpoint of an interrupted
                # leg is redone, and counted once)
                add_time(pool)
                ev.update(episode=ep, wall_s=state["wall_seconds"])
                state["curve"].append(ev)
                tb.add_scalar("eval/success", ev["success_rate"], ep)
                tb.add_scalar("eval/reward", ev["reward_mean"], ep)
                with open(out / "metrics.jsonl", "a") as fh:
                    fh.write(json.dumps(ev) + "\n")
                bar.set_postfix(success=f"{ev['success_rate']:.2f}", reward=f"{ev['reward_mean']:.2f}")
                if ev["success_rate"] > state["best_success"]:
                    state["best_success"] = ev["success_rate"]
                    save(best_path)
                chosen = state.get("selected")
                if cfg.select_episodes and (chosen is None or ev["validation_reward"] > chosen["validation_reward"]):
                    state["selected"] = {k: ev[k] for k in ("episode", "success_rate", "reward_mean", "validation_reward",
                                                             "reference_success_rate")}
                    tb.add_scalar("eval/selected_episode", ep, ep)
                    save(selected_path)
            if ep % cfg.checkpoint_every < n or ep >= cfg.episodes:
                save(last_path)
                replay.save(replay_path)
                if refiner is not None:
                    refiner.store.save(clips_path)
                    refiner.export(out / "classifier_refined.pt")
    bar.close()
    tb.close()
    scenes.close()
    add_time(pool)
    save(last_path)
    selected = state.get("selected")  # runs resumed from before selection existed may lack it
    summary = {"task": cfg.task, "reward": cfg.reward, "episodes": state["episode"],
               "final_success": state["curve"][-1]["success_rate"] if state["curve"] else None,
               "best_success": state["best_success"], "curve": state["curve"],
               # the checkpoint the validation reward chose, and its test figures
               "selected": selected,
               "selected_success": selected["success_rate"] if selected else None,
               # processor time of this process and its simulation workers, over every leg (runs
               # started before session 11 counted this process only in the legs before)
               "cpu_hours": state["cpu_seconds"] / 3600,
               "oracle_episodes": state.get("oracle_episodes", 0),  # exploring episodes that acted the oracle
               "wall_hours": state["wall_seconds"] / 3600,  # every leg of a resumed run
               "code_version": started_code}  # the commit this call ran (a resumed run: its last leg's)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def load_policy(run: str | os.PathLike, which: str = "last", device: str | None = None) -> tuple[DDPGCEM, dict]:
    """A trained learner from a run directory, on ``device`` (default: the one it was trained on).

    ``which``: ``last`` (the final policy, the default: over the 58 benchmark runs of today's and the
    previous stage-1 defaults it scored 0.08 and 0.015 above ``selected``), ``selected`` (best by the
    reward on validation scenes; runs from before it existed fall back to ``last``) or ``best``
    (best by the success predicate on the test scenes, optimistic).
    """
    import torch

    if which not in CHECKPOINTS:
        raise ValueError(f"unknown checkpoint {which!r}; choose one of {CHECKPOINTS}")
    run = Path(run)
    path = run / f"{which}.pt"
    if not path.exists():
        alt = run / "last.pt"
        if which != "last" and alt.exists():
            path = alt
        else:
            raise FileNotFoundError(f"no checkpoint {path}: train one with `c2r train single --out {run}`")
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    if "learner" not in ckpt or "config" not in ckpt:
        raise ValueError(f"{path} is not a concept2robot policy checkpoint (missing learner/config)")
    ckpt["loaded_from"] = path.name
    cfg = SingleTaskConfig.from_dict(ckpt["config"])
    if device is not None:
        cfg.ddpg.device = device
    learner = build_learner(cfg, ckpt["state"].get("stage", "forces"))
    learner.load_state_dict(ckpt["learner"])
    return learner, ckpt
