"""Reward models: one protocol, scored in batches over episode records.

The learner only ever sees ``RewardModel.score(records) -> (N,) float array``. Three kinds:

* :class:`VideoClassifierReward`: the paper's reward, the classifier's belief that the robot's
  video shows the task's Sth-Sth class. ``transform="prob"`` gives the softmax probability
  p in [0, 1]; ``"sigmoid"`` the reference's ``sigmoid(174 p - 2)`` (0.27 at chance, ~1 at p = 1),
  which rewards small gains over chance more steeply.
* :class:`ImageClassifierReward`: the same from the first and last frame only (ablation H2).
* :class:`SuccessReward`: the handcrafted baseline from a task's success predicate.
* :class:`ClassifierEnsembleReward`: several classifiers' beliefs combined (geometric mean by
  default): a motion must fool every member to score high.

Failed episodes (left the table, arm collided: ``record.failed``) get ``failed_reward`` (-0.1 as
in the reference) without being scored, so a crash can never look like success.

The task's class index is ``record.task_id``: tasks use label-file ids, and the classifier has
one output per label-file id, checked against the shipped label set when the reward is built.
"""
from __future__ import annotations

import os
from typing import Callable, Protocol, Sequence, runtime_checkable

import numpy as np
import torch

from concept2robot.demos.sthsth import LabelSet, clip_from_frames, load_labels
from concept2robot.rewards.training import checkpoint_kind, load_classifier
from concept2robot.sim.record import MAIN_VIEW, EpisodeRecord

__all__ = [
    "FAILED_REWARD",
    "RewardModel",
    "VideoClassifierReward",
    "ImageClassifierReward",
    "SuccessReward",
    "ClassifierEnsembleReward",
    "ENSEMBLE_COMBINES",
    "make_reward",
    "REWARD_KINDS",
    "REWARD_TRANSFORMS",
    "convert_rewards",
    "reward_views",
]

FAILED_REWARD = -0.1
REWARD_TRANSFORMS = ("prob", "sigmoid", "log")
ENSEMBLE_COMBINES = ("geomean", "min", "mean")


def transform_probability(p: np.ndarray, transform: str, num_classes: int) -> np.ndarray:
    """The task class's probability p as a reward: "prob" p; "log" 1 + log10(p) / 4 (0 at p = 1e-4);
    "sigmoid" the reference's sigmoid(num_classes p - 2)."""
    if transform == "prob":
        return p
    if transform == "log":
        return 1.0 + np.log10(np.maximum(p, 1e-4)) / 4.0
    return 1.0 / (1.0 + np.exp(-(num_classes * p - 2.0)))


def convert_rewards(rewards: np.ndarray, source: str, target: str, num_classes: int) -> np.ndarray:
    """Rewards under transform ``source`` -> the same episodes' rewards under ``target``.

    Why: a run may change its transform part-way (``forces_reward_transform``); its stored rewards are
    then re-expressed rather than rescored, since the buffer keeps no videos. A failed episode's reward
    (negative) is kept. "prob" and "log" invert exactly (log's floor p = 1e-4 stays the floor); the
    sigmoid saturates (1.0 from p = 0.2 on in float32), so it cannot be a source.
    """
    for name, t in (("source", source), ("target", target)):
        if t not in REWARD_TRANSFORMS:
            raise ValueError(f"{name} transform must be one of {REWARD_TRANSFORMS}, got {t!r}")
    r = np.asarray(rewards, dtype=np.float64)
    if source == target:
        return r.copy()
    if source == "sigmoid":
        raise ValueError("rewards under the sigmoid transform cannot be converted: it saturates, so p is lost; "
                         "start from prob or log")
    p = r if source == "prob" else 10.0 ** (4.0 * (r - 1.0))
    return np.where(r < 0, r, transform_probability(np.clip(p, 0.0, 1.0), target, num_classes))


def score_unless_failed(records: Sequence[EpisodeRecord], score_records: Callable, failed_reward: float) -> np.ndarray:
    """``score_records(records)`` for the records that did not fail; ``failed_reward`` for the rest."""
    rewards = np.full(len(records), failed_reward, dtype=np.float32)
    ok = [i for i, r in enumerate(records) if not r.failed]
    if ok:
        rewards[ok] = score_records([records[i] for i in ok])
    return rewards


def reward_views(reward) -> tuple[str, ...]:
    """The cameras other than the main one whose videos ``reward`` reads (``EpisodeRecord.views``); the
    episodes it scores must be filmed from them too (``SimConfig.views``, ``EpisodePool(views=...)``)."""
    return tuple(getattr(reward, "views", ()))


@runtime_checkable
class RewardModel(Protocol):
    """Anything that scores a batch of episodes; one float per record."""

    def score(self, records: Sequence[EpisodeRecord]) -> np.ndarray: ...


class VideoClassifierReward:
    """Reward = the video classifier's score of the task's class on the episode's frames.

    Frames go through exactly the evaluation preprocessing stored in the checkpoint: sampled to
    the clip length (one frame per equal time segment; a video shorter than the clip repeats
    frames in order, where the reference padded with the last frame, so a 50-frame robot episode
    and a 2-6 s human clip share one time base as in training), short-side resize, centre crop,
    ImageNet normalisation. It scores the video of the camera its data set was filmed from
    (``view``: ``checkpoint_camera``; the front camera's ``record.frames`` unless the data say otherwise).
    """

    kind = "video"

    def __init__(
        self,
        ckpt: str | os.PathLike,
        transform: str = "prob",
        device: str | torch.device = "cpu",
        batch_size: int = 16,
        failed_reward: float = FAILED_REWARD,
        labels: LabelSet | None = None,
    ):
        if transform not in REWARD_TRANSFORMS:
            raise ValueError(f"transform must be one of {REWARD_TRANSFORMS}, got {transform!r}")
        self.ckpt = str(ckpt)
        self.transform = transform
        self.device = torch.device(device)
        self.batch_size = max(1, int(batch_size))
        self.failed_reward = float(failed_reward)
        self.labels = labels if labels is not None else load_labels()
        self.model, self.clip = load_classifier(
            ckpt, self.device, num_classes=len(self.labels), labels=self.labels, kind=self.kind
        )
        self.num_classes = len(self.labels)
        self.view = self.model.c2r_camera  # the camera its data set was filmed from

    @property
    def views(self) -> tuple[str, ...]:
        return () if self.view == MAIN_VIEW else (self.view,)

    def class_index(self, task_id: int) -> int:
        """The classifier output that scores a task: its label-file id."""
        tid = int(task_id)
        if not 0 <= tid < self.num_classes:
            raise ValueError(f"task id {task_id} is not a class of the classifier (0..{self.num_classes - 1})")
        return tid

    @torch.no_grad()
    def probabilities(self, frames: Sequence[np.ndarray]) -> np.ndarray:
        """(N, num_classes) softmax probabilities for N videos, each (K, H, W, 3) uint8."""
        out = np.zeros((len(frames), self.num_classes), dtype=np.float32)
        for start in range(0, len(frames), self.batch_size):
            chunk = frames[start : start + self.batch_size]
            out[start : start + len(chunk)] = self.clip_probabilities(self.preprocess(chunk))
        return out

    def preprocess(self, frames: Sequence[np.ndarray]) -> torch.Tensor:
        """N videos (K, H, W, 3) uint8 -> the (N, ...) clip batch this classifier reads."""
        clips = []
        for f in frames:
            f = np.asarray(f)
            if f.ndim != 4 or f.shape[0] == 0:
                raise ValueError(f"episode video must be (K>0, H, W, 3), got shape {f.shape}")
            clips.append(clip_from_frames(f, self.clip, augment=False))
        return torch.stack(clips)

    @torch.no_grad()
    def clip_probabilities(self, clips: torch.Tensor) -> np.ndarray:
        """(N, num_classes) softmax probabilities for N clips already preprocessed (normalised)."""
        return torch.softmax(self.model(clips.to(self.device)).float(), dim=1).cpu().numpy()

    def _transform(self, p: np.ndarray) -> np.ndarray:
        return transform_probability(p, self.transform, self.num_classes)

    def score_videos(self, frames: Sequence[np.ndarray], task_ids: Sequence[int]) -> np.ndarray:
        """Rewards for raw videos (no failure handling): one per (video, task id) pair."""
        if len(frames) != len(task_ids):
            raise ValueError(f"{len(frames)} videos but {len(task_ids)} task ids")
        idx = np.array([self.class_index(t) for t in task_ids], dtype=int)
        if len(idx) == 0:
            return np.zeros(0, dtype=np.float32)
        probs = self.probabilities(frames)
        return self._transform(probs[np.arange(len(idx)), idx]).astype(np.float32)

    def score(self, records: Sequence[EpisodeRecord]) -> np.ndarray:
        """One reward per record; failed episodes get ``failed_reward`` and are not scored."""
        return score_unless_failed(
            records, lambda ok: self.score_videos([r.video(self.view) for r in ok], [r.task_id for r in ok]),
            self.failed_reward)


class ImageClassifierReward(VideoClassifierReward):
    """Reward from the first + last frame classifier (ablation H2); same interface and transforms."""

    kind = "image"


class SuccessReward:
    """The handcrafted baseline: ``success`` if ``predicate(record)`` holds, else ``failure``.

    The task framework passes the task's success predicate; failed episodes get ``failed_reward``.
    """

    def __init__(
        self,
        predicate: Callable[[EpisodeRecord], bool],
        success: float = 1.0,
        failure: float = 0.0,
        failed_reward: float = FAILED_REWARD,
    ):
        if not callable(predicate):
            raise TypeError("SuccessReward needs a callable record -> bool")
        self.predicate = predicate
        self.success, self.failure, self.failed_reward = float(success), float(failure), float(failed_reward)

    def score(self, records: Sequence[EpisodeRecord]) -> np.ndarray:
        return np.array(
            [self.failed_reward if r.failed else (self.success if self.predicate(r) else self.failure) for r in records],
            dtype=np.float32,
        )


class ClassifierEnsembleReward:
    """Reward from several classifiers of one kind: their task-class probabilities combined, then
    transformed as in :class:`VideoClassifierReward`.

    Why: the learner searches for whatever a classifier scores high, and the motions that fool one
    classifier (carrying the block the wrong way, lifting a pulled cube) are often scored low by
    another trained on other demonstrations (measured on the final policies of tasks 42 and 87:
    0.51 and 0.90 under one classifier, 0.05 and 0.06 under the other, the oracle 0.76-0.87 under
    both). ``combine``: "geomean" (default; a member near zero vetoes), "min", or "mean".

    A video ensemble may include image (first + last frame) classifiers: each member reads the clip
    its own checkpoint was trained on. Why: the video classifier pays the demonstrators' motion and
    cannot see a put's outcome in a few pixels (``benchmarks/put_probe.py``), while an image member
    at native resolution sees the final state, so their geometric mean needs both the motion and
    the outcome. An image ensemble takes image members only.

    Members may read different cameras (each its ``view``, the camera its data set was filmed from):
    a classifier of the front view and one of the side view together see motion along the front
    camera's axis, which the front view alone sees only as a change of size.
    """

    def __init__(
        self,
        ckpts: Sequence[str | os.PathLike],
        kind: str = "video",
        combine: str = "geomean",
        transform: str = "prob",
        device: str | torch.device = "cpu",
        batch_size: int = 16,
        failed_reward: float = FAILED_REWARD,
        labels: LabelSet | None = None,
    ):
        if len(ckpts) < 2:
            raise ValueError(f"an ensemble needs at least 2 classifier checkpoints, got {len(ckpts)}")
        if combine not in ENSEMBLE_COMBINES:
            raise ValueError(f"combine must be one of {ENSEMBLE_COMBINES}, got {combine!r}")
        if transform not in REWARD_TRANSFORMS:
            raise ValueError(f"transform must be one of {REWARD_TRANSFORMS}, got {transform!r}")
        if kind not in CLASSIFIER_REWARDS:
            raise ValueError(f"an ensemble's kind must be one of {CLASSIFIER_REWARDS}, got {kind!r}")
        labels = labels if labels is not None else load_labels()
        self.members = []
        for c in ckpts:  # an image ensemble's members are checked to be image classifiers when loaded
            cls = ImageClassifierReward if kind == "image" or checkpoint_kind(c) == "image" else VideoClassifierReward
            self.members.append(cls(c, transform="prob", device=device, batch_size=batch_size, labels=labels))
        self.kind, self.combine, self.transform = kind, combine, transform
        self.failed_reward = float(failed_reward)
        self.num_classes = len(labels)

    @property
    def views(self) -> tuple[str, ...]:
        return tuple(sorted({v for m in self.members for v in m.views}))

    def combined_probability(self, probs: np.ndarray) -> np.ndarray:
        """(M, N) member probabilities of each video's task class -> (N,) combined."""
        if self.combine == "geomean":
            return np.exp(np.log(np.maximum(probs, 1e-8)).mean(0))
        return probs.min(0) if self.combine == "min" else probs.mean(0)

    def member_scores(self, frames: Sequence[np.ndarray], task_ids: Sequence[int],
                      views: dict[str, Sequence[np.ndarray]] | None = None) -> np.ndarray:
        """(M, N) each member's probability of each video's task class. ``frames``: the main camera's
        videos; ``views``: the same episodes from each other camera a member reads. Members that read
        the same camera and clip (length, size, normalisation) share one preprocessing of each batch."""
        by_view = {MAIN_VIEW: frames, **(views or {})}
        for name, videos in by_view.items():
            if len(videos) != len(task_ids):
                raise ValueError(f"{len(videos)} videos from camera {name!r} but {len(task_ids)} task ids")
        missing = sorted({m.view for m in self.members} - set(by_view))
        if missing:
            raise ValueError(f"ensemble members read cameras {missing}, but only {sorted(by_view)} videos were "
                             "given; score EpisodeRecords filmed from them (EpisodePool(views=reward_views(reward)))")
        idx = np.array([self.members[0].class_index(t) for t in task_ids], dtype=int)
        out = np.zeros((len(self.members), len(task_ids)), dtype=np.float32)
        step = self.members[0].batch_size
        for start in range(0, len(task_ids), step):
            rows = np.arange(start, min(start + step, len(task_ids)))
            clips: dict = {}
            for i, m in enumerate(self.members):
                key = (m.view, m.clip)
                if key not in clips:
                    clips[key] = m.preprocess(by_view[m.view][start : start + step])
                out[i, rows] = m.clip_probabilities(clips[key])[np.arange(len(rows)), idx[rows]]
        return out

    def score_videos(self, frames: Sequence[np.ndarray], task_ids: Sequence[int],
                     views: dict[str, Sequence[np.ndarray]] | None = None) -> np.ndarray:
        """Rewards for raw videos (no failure handling): one per (video, task id) pair."""
        if len(frames) == 0:
            return np.zeros(0, dtype=np.float32)
        return self.reward_of(self.member_scores(frames, task_ids, views))

    def reward_of(self, member_probs: np.ndarray) -> np.ndarray:
        """(M, N) member probabilities -> (N,) rewards: combined, then transformed."""
        p = self.combined_probability(member_probs)
        return transform_probability(p, self.transform, self.num_classes).astype(np.float32)

    def score(self, records: Sequence[EpisodeRecord]) -> np.ndarray:
        """One reward per record; failed episodes get ``failed_reward`` and are not scored."""
        return self.score_with_members(records)[0]

    def score_with_members(self, records: Sequence[EpisodeRecord]) -> tuple[np.ndarray, np.ndarray]:
        """One pass over the members: (N,) rewards as :meth:`score`, and (M, N) each member's
        probability of the task's class (NaN for failed episodes). Why: probes report both."""
        members = np.full((len(self.members), len(records)), np.nan, dtype=np.float32)
        ok = [i for i, r in enumerate(records) if not r.failed]

        def score_and_keep(done: list[EpisodeRecord]):
            probs = self.member_scores([r.frames for r in done], [r.task_id for r in done],
                                       {v: [r.video(v) for r in done] for v in self.views})
            members[:, ok] = probs
            return self.reward_of(probs)

        return score_unless_failed(records, score_and_keep, self.failed_reward), members


CLASSIFIER_REWARDS = ("video", "image")  # the reward kinds scored by a learnt classifier
REWARD_KINDS = CLASSIFIER_REWARDS + ("success",)


def make_reward(
    kind: str,
    *,
    ckpt: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
    predicate: Callable[[EpisodeRecord], bool] | None = None,
    **kwargs,
) -> RewardModel:
    """Build a reward by kind: "video" / "image" need ``ckpt`` (a list of 2+ checkpoints: an
    ensemble, see :class:`ClassifierEnsembleReward`), "success" needs ``predicate``."""
    if kind in CLASSIFIER_REWARDS:
        if ckpt is None or (not isinstance(ckpt, (str, os.PathLike)) and len(ckpt) == 0):
            raise ValueError(f"a {kind} classifier reward needs a checkpoint (ckpt=...)")
        if not isinstance(ckpt, (str, os.PathLike)):
            if len(ckpt) > 1:
                return ClassifierEnsembleReward(list(ckpt), kind=kind, **kwargs)
            ckpt = ckpt[0]
        kwargs.pop("combine", None)
        cls = VideoClassifierReward if kind == "video" else ImageClassifierReward
        return cls(ckpt, **kwargs)
    if kind == "success":
        if predicate is None:
            raise ValueError("a success reward needs the task's predicate (predicate=...)")
        return SuccessReward(predicate, **kwargs)
    raise ValueError(f"unknown reward kind {kind!r}; choose one of {REWARD_KINDS}")


def roc_auc(pos: np.ndarray, neg: np.ndarray) -> float | None:
    """Reward fidelity: probability that a random positive outscores a random negative (ties count
    half); None without both kinds."""
    pos, neg = np.asarray(pos, np.float64), np.asarray(neg, np.float64)
    if len(pos) == 0 or len(neg) == 0:
        return None
    diff = pos[:, None] - neg[None, :]
    return float((diff > 0).mean() + 0.5 * (diff == 0).mean())
