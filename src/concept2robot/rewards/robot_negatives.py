"""Robot-domain negatives for the video classifier: the policy's own episodes teach the reward.

Why: the classifier learns from hand demonstrations only, so every robot video lies outside its
training data, and stage 1 finds robot motions near a class that score as high as the real task
(drag-then-release for "Pulling ...", see benchmarks/results/single_task.json). As in VICE
(Fu et al., 2018), the learner's episodes become negatives of their task's class while the
demonstrations stay positives:

    loss = CE(demos) + weight * mean over policy clips of -log(1 - p_c(clip))

and the refinement alternates with stage 1, so the reward keeps moving away from whatever the
policy currently does that the demonstrations do not. The negative term only lowers class c on
the policy's clips; the cross-entropy keeps the demos' classes, so the classifier must find what
separates the policy's motion from the demonstrated one.

:class:`ClipStore` keeps the clips of the episodes in the replay buffer (same slots, uint8, the
exact centre-crop the reward scores), so after each refinement every stored reward is rescored
with the current classifier and the critic never regresses stale rewards.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from concept2robot.demos.sthsth import ClipConfig, SthSthDataset, clip_from_frames, collate_clips, normalize_clip

__all__ = ["RefineConfig", "negative_class_loss", "ClipStore", "ClassifierRefiner"]


class _ReverseGradient(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x):
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad):
        return -grad


def _final_linear(model: torch.nn.Module) -> torch.nn.Linear:
    for name in ("head", "fc"):
        layer = getattr(model, name, None)
        if isinstance(layer, torch.nn.Linear):
            return layer
    linears = [m for m in model.modules() if isinstance(m, torch.nn.Linear)]
    if not linears:
        raise ValueError("domain alignment needs a classifier that ends in a Linear layer")
    return linears[-1]


@dataclass
class RefineConfig:
    """How often and how hard the classifier is refined on the policy's episodes."""

    every: int = 100  # episodes between refinements
    start: int = 100  # first refinement after this many episodes
    steps: int = 30  # gradient steps per refinement
    batch: int = 16  # demo clips and negative clips per step (each)
    weight: float = 1.0  # weight of the negative term
    domain_weight: float = 0.0  # weight of the adversarial hand-vs-robot feature alignment (DANN); 0: off
    lr: float = 1e-4
    recent: int = 400  # negatives are drawn from the newest `recent` stored episodes
    demos: str | None = None  # demonstration set (Sth-Sth layout); default: the classifier's own
    cache_dir: str | None = None  # decoded-frame cache of the demos

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "RefineConfig":
        return cls(**d)


def negative_class_loss(logits: torch.Tensor, classes: torch.Tensor) -> torch.Tensor:
    """Mean of -log(1 - p_c) over the batch, computed stably from the logits.

    log(1 - p_c) = logsumexp over the other classes - logsumexp over all classes.
    """
    if logits.ndim != 2 or classes.shape != logits.shape[:1]:
        raise ValueError(f"logits must be (N, C) and classes (N,); got {tuple(logits.shape)}, {tuple(classes.shape)}")
    others = logits.scatter(1, classes[:, None], float("-inf"))
    return (torch.logsumexp(logits, 1) - torch.logsumexp(others, 1)).mean()


class ClipStore:
    """uint8 clips (3, T, S, S) and their class, one per replay slot (a ring of ``capacity``)."""

    def __init__(self, capacity: int, clip: ClipConfig):
        self.capacity = int(capacity)
        self.clip = clip
        self.clips = np.zeros((0, 3, clip.clip_len, clip.size, clip.size), np.uint8)
        self.classes = np.zeros(0, np.int64)
        self.valid = np.zeros(0, bool)  # failed episodes keep their -0.1 and are never negatives
        self.next = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def _grow(self, need: int) -> None:
        if need <= len(self.clips):
            return
        new = min(self.capacity, max(need, 2 * len(self.clips), 64))
        pad = new - len(self.clips)
        self.clips = np.concatenate([self.clips, np.zeros((pad, *self.clips.shape[1:]), np.uint8)])
        self.classes = np.concatenate([self.classes, np.zeros(pad, np.int64)])
        self.valid = np.concatenate([self.valid, np.zeros(pad, bool)])

    def add(self, frames: np.ndarray | None, task_class: int) -> int:
        """Store one episode's clip (``frames`` None for a failed episode); returns its slot."""
        slot = self.next
        self.next = (slot + 1) % self.capacity
        if self.size < self.capacity:
            self._grow(self.size + 1)
            self.size += 1
        if frames is None:
            self.valid[slot] = False
        else:
            self.clips[slot] = clip_from_frames(frames, self.clip, augment=False, normalize=False).numpy()
            self.valid[slot] = True
        self.classes[slot] = int(task_class)
        return slot

    def newest(self, n: int) -> np.ndarray:
        """Slots of the newest ``n`` valid episodes."""
        order = (self.next - 1 - np.arange(self.size)) % self.capacity if self.size == self.capacity else np.arange(self.size)[::-1]
        order = order[self.valid[order]]
        return order[: int(n)]

    def save(self, path: str | os.PathLike) -> None:
        path = Path(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, clips=self.clips[: self.size], classes=self.classes[: self.size], valid=self.valid[: self.size],
                     meta=np.array(json.dumps({"capacity": self.capacity, "next": self.next, "clip": self.clip.to_dict()})))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ClipStore":
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            store = cls(meta["capacity"], ClipConfig.from_dict(meta["clip"]))
            n = len(z["classes"])
            store._grow(n)
            store.clips[:n], store.classes[:n], store.valid[:n] = z["clips"], z["classes"], z["valid"]
        store.size, store.next = n, int(meta["next"])
        return store


class ClassifierRefiner:
    """Fine-tunes a :class:`~concept2robot.rewards.reward.VideoClassifierReward`'s network in place.

    Holds its own Adam state and generators, so a run that saves :meth:`state_dict` and loads it
    after an interruption refines exactly as the uninterrupted run would.
    """

    def __init__(self, reward, cfg: RefineConfig, capacity: int, seed: int = 0):
        from concept2robot.rewards.training import checkpoint_info

        self.reward, self.cfg = reward, cfg
        self.model, self.clip = reward.model, reward.clip
        demos = cfg.demos or checkpoint_info(reward.ckpt).get("config", {}).get("data_dir")
        if not demos or not Path(demos).exists():
            raise FileNotFoundError(
                f"refining the classifier needs its demonstration set; {demos!r} is missing (set refine.demos=DIR)")
        c = self.clip
        self.demos = SthSthDataset(demos, "train", clip_len=c.clip_len, size=c.size, short_side=c.short_side,
                                   sampling=c.sampling, train_augment=True, cache_dir=cfg.cache_dir,
                                   labels=reward.labels)
        if len(self.demos) == 0:
            raise ValueError(f"no training videos in {demos}")
        self.store = ClipStore(capacity, self.clip)
        self.domain = None  # features -> "is this a robot clip?" (domain alignment only)
        params = list(self.model.parameters())
        if cfg.domain_weight > 0:
            head = _final_linear(self.model)
            self._features: list[torch.Tensor] = []
            head.register_forward_pre_hook(lambda _m, inp: self._features.append(inp[0]))
            self.domain = torch.nn.Sequential(torch.nn.Linear(head.in_features, 64), torch.nn.ReLU(),
                                              torch.nn.Linear(64, 1)).to(reward.device)
            params += list(self.domain.parameters())
        self.opt = torch.optim.Adam(params, lr=cfg.lr)
        self.rng = np.random.default_rng([seed, 77])
        self.rounds = 0

    # --- data ---------------------------------------------------------------------------------
    def _demo_batches(self) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        while True:
            idx = self.rng.permutation(len(self.demos))
            for start in range(0, len(idx) - self.cfg.batch + 1, self.cfg.batch):
                torch.manual_seed(int(self.rng.integers(2**31)))  # the demos' crops and jitter draw from it
                batch = collate_clips([self.demos[int(i)] for i in idx[start:start + self.cfg.batch]])
                if batch is not None:
                    yield batch

    def _as_input(self, clips: np.ndarray) -> torch.Tensor:
        return normalize_clip(torch.as_tensor(clips), self.clip).to(self.reward.device)

    # --- refinement ---------------------------------------------------------------------------
    def refine(self) -> dict:
        """``steps`` gradient steps on demos + the newest policy clips as negatives of their class."""
        pool = self.store.newest(self.cfg.recent)
        if len(pool) == 0:
            return {}
        dev = self.reward.device
        self.model.train()
        demos = self._demo_batches()
        ce_sum = neg_sum = dom_sum = 0.0
        for _ in range(self.cfg.steps):
            x_demo, y_demo = next(demos)
            slots = self.rng.choice(pool, size=min(self.cfg.batch, len(pool)), replace=len(pool) < self.cfg.batch)
            x_neg = self._as_input(self.store.clips[slots])
            y_neg = torch.as_tensor(self.store.classes[slots], device=dev)
            if self.domain is not None:
                self._features.clear()
            logits = self.model(torch.cat([x_demo.to(dev), x_neg]))
            ce = F.cross_entropy(logits[: len(y_demo)], y_demo.to(dev))
            neg = negative_class_loss(logits[len(y_demo):], y_neg)
            loss = ce + self.cfg.weight * neg
            if self.domain is not None:
                # the discriminator learns hand vs robot; the reversed gradient makes the classifier's
                # features hide it, so negatives must be explained by the motion, not the embodiment
                feats = _ReverseGradient.apply(self._features[-1])
                is_robot = torch.cat([torch.zeros(len(y_demo)), torch.ones(len(slots))]).to(dev)
                dom = F.binary_cross_entropy_with_logits(self.domain(feats).squeeze(1), is_robot)
                loss = loss + self.cfg.domain_weight * dom
                dom_sum += float(dom.detach())
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            self.opt.step()
            ce_sum += float(ce.detach())
            neg_sum += float(neg.detach())
        self.model.eval()
        self.rounds += 1
        out = {"refine/ce": ce_sum / self.cfg.steps, "refine/negative": neg_sum / self.cfg.steps}
        if self.domain is not None:
            out["refine/domain"] = dom_sum / self.cfg.steps
        return out

    @torch.no_grad()
    def rescore(self, slots: Sequence[int] | None = None) -> np.ndarray:
        """The current reward of stored clips (all slots by default); failed episodes keep -0.1."""
        slots = np.arange(self.store.size) if slots is None else np.asarray(slots, int)
        out = np.full(len(slots), self.reward.failed_reward, np.float32)
        ok = np.flatnonzero(self.store.valid[slots])
        for start in range(0, len(ok), 64):
            part = ok[start:start + 64]
            s = slots[part]
            p = self.reward.clip_probabilities(self._as_input(self.store.clips[s]))
            out[part] = self.reward._transform(p[np.arange(len(s)), self.store.classes[s]])
        return out

    def export(self, path: str | os.PathLike) -> Path:
        """The refined network as an ordinary classifier checkpoint (usable as --classifier)."""
        from concept2robot.rewards.training import _read_checkpoint, _save_atomic

        ckpt = _read_checkpoint(self.reward.ckpt)
        ckpt["model"] = {k: v.detach().cpu() for k, v in self.model.state_dict().items()}
        ckpt["refined"] = {"from": self.reward.ckpt, "rounds": self.rounds, **self.cfg.to_dict()}
        _save_atomic(ckpt, Path(path))
        return Path(path)

    # --- persistence --------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "opt": self.opt.state_dict(),
                "domain": self.domain.state_dict() if self.domain is not None else None,
                "rng": self.rng.bit_generator.state, "rounds": self.rounds}

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        if self.domain is not None:
            self.domain.load_state_dict(state["domain"])
        self.opt.load_state_dict(state["opt"])
        self.rng.bit_generator.state = state["rng"]
        self.rounds = int(state["rounds"])
        self.model.eval()
