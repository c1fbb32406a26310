"""Replay buffer of bandit episodes: (initial image, instruction, action, reward, success).

Why this layout: the reference stored images as float32 (12 GB per agent); here an image is uint8
(57.6 kB at 120 x 160 x 3), an instruction is a small int into a list of strings (the strings are
encoded by the cached language model when a batch is used), actions and rewards are float32. So 50k
episodes take ~2.9 GB, and arrays grow by doubling, so a short run never reserves the full bound.

Memory bound: ``capacity`` episodes and/or ``max_bytes``; the smaller wins; when full the oldest episode
is overwritten (FIFO).

Bad data policy: ``add`` / ``add_batch`` **raise ValueError** on a non-finite reward or action, a wrong
shape, or a non-uint8 image, and leave the buffer unchanged (a batch is checked completely before any
row is written). The training loop decides whether to skip-and-count or stop; the buffer is never
poisoned.

``save`` / ``load`` write and read one ``.npz`` (storage order + write position, no pickle), so a resumed
run holds, overwrites and samples exactly what the uninterrupted run would have.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from concept2robot.models.language import normalise_instruction


@dataclass
class Batch:
    """A sampled batch; ``instructions`` are the strings of ``instruction_ids`` (what the networks read)."""

    images: np.ndarray  # (B, H, W, 3) uint8
    instruction_ids: np.ndarray  # (B,) int32
    instructions: list[str]
    actions: np.ndarray  # (B, A) float32
    rewards: np.ndarray  # (B,) float32
    successes: np.ndarray  # (B,) bool
    indices: np.ndarray  # (B,) storage slots (for debugging / prioritisation later)

    def __len__(self) -> int:
        return len(self.rewards)


class ReplayBuffer:
    """FIFO store of bandit episodes with a bound in episodes and/or bytes."""

    def __init__(
        self,
        capacity: int | None = 50_000,
        max_bytes: int | None = None,
        image_shape: tuple[int, int, int] = (120, 160, 3),
        action_dim: int = 350,
        instructions: Sequence[str] = (),
    ) -> None:
        self.image_shape = tuple(int(x) for x in image_shape)
        self.action_dim = int(action_dim)
        if capacity is None and max_bytes is None:
            raise ValueError("give capacity (episodes) or max_bytes: the buffer must be bounded")
        cap = np.inf if capacity is None else int(capacity)
        if max_bytes is not None:
            cap = min(cap, int(max_bytes) // self.bytes_per_episode)
        if cap < 1:
            raise ValueError(
                f"bound too small: capacity={capacity}, max_bytes={max_bytes}, one episode takes {self.bytes_per_episode} bytes"
            )
        self.capacity = int(cap)
        self.max_bytes = None if max_bytes is None else int(max_bytes)
        self.vocab: list[str] = []
        self._vocab_index: dict[str, int] = {}
        for s in instructions:
            self.instruction_id(s)
        self.total_added = 0  # episodes ever added (including overwritten ones)
        self._next = 0  # slot of the next write
        self._size = 0
        self._alloc = 0
        self._images = np.empty((0, *self.image_shape), np.uint8)
        self._instr = np.empty(0, np.int32)
        self._actions = np.empty((0, self.action_dim), np.float32)
        self._rewards = np.empty(0, np.float32)
        self._success = np.empty(0, bool)

    # --- sizes ------------------------------------------------------------------------------------
    @property
    def bytes_per_episode(self) -> int:
        return int(np.prod(self.image_shape)) + 4 + 4 * self.action_dim + 4 + 1

    @property
    def nbytes(self) -> int:
        """Bytes currently allocated for episodes."""
        return self._alloc * self.bytes_per_episode

    def __len__(self) -> int:
        return self._size

    def instruction_id(self, text: str) -> int:
        """Id of an instruction string, adding it to the vocabulary if new."""
        t = normalise_instruction(text)
        if t not in self._vocab_index:
            self._vocab_index[t] = len(self.vocab)
            self.vocab.append(t)
        return self._vocab_index[t]

    # --- adding -----------------------------------------------------------------------------------
    def _grow(self, need: int) -> None:
        if need <= self._alloc:
            return
        new = min(self.capacity, max(need, 2 * self._alloc, 256))

        def grow(a: np.ndarray) -> np.ndarray:
            out = np.empty((new, *a.shape[1:]), a.dtype)
            out[: len(a)] = a
            return out

        self._images, self._instr, self._actions = grow(self._images), grow(self._instr), grow(self._actions)
        self._rewards, self._success = grow(self._rewards), grow(self._success)
        self._alloc = new

    def _check(self, images, instructions, actions, rewards, successes):
        images = np.asarray(images)
        n = images.shape[0] if images.ndim == 4 else -1
        if images.dtype != np.uint8 or images.shape[1:] != self.image_shape or n < 0:
            raise ValueError(f"images must be uint8 (N, {', '.join(map(str, self.image_shape))}); got {images.dtype} {images.shape}")
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (n, self.action_dim):
            raise ValueError(f"actions must have shape ({n}, {self.action_dim}); got {actions.shape}")
        rewards = np.asarray(rewards, dtype=np.float64).reshape(-1)
        successes = np.asarray(successes, dtype=bool).reshape(-1)
        if rewards.shape != (n,) or successes.shape != (n,) or len(instructions) != n:
            raise ValueError(f"need {n} rewards, successes and instructions; got {rewards.shape[0]}, {successes.shape[0]}, {len(instructions)}")
        if not np.isfinite(rewards).all():
            raise ValueError(f"non-finite reward(s) at rows {np.flatnonzero(~np.isfinite(rewards)).tolist()}; nothing added")
        bad = ~np.isfinite(actions).all(axis=1)
        if bad.any():
            raise ValueError(f"non-finite action(s) at rows {np.flatnonzero(bad).tolist()}; nothing added")
        if (np.abs(actions) > np.finfo(np.float32).max).any():
            raise ValueError("action values overflow float32; nothing added")
        ids = []
        for s in instructions:
            if isinstance(s, (int, np.integer)):
                if not 0 <= int(s) < len(self.vocab):
                    raise ValueError(f"instruction id {s} not in the vocabulary (size {len(self.vocab)})")
                ids.append(int(s))
            else:
                normalise_instruction(s)  # validate before the vocabulary changes
                ids.append(None)
        return images, ids, actions, rewards, successes

    def add_batch(
        self,
        images: np.ndarray,
        instructions: Sequence[str | int],
        actions: np.ndarray,
        rewards: np.ndarray,
        successes: np.ndarray | None = None,
    ) -> None:
        """Add N episodes at once (all checked first; ValueError and no change if any is bad)."""
        if successes is None:
            successes = np.zeros(len(instructions), bool)
        images, ids, actions, rewards, successes = self._check(images, list(instructions), actions, rewards, successes)
        ids = [self.instruction_id(s) if i is None else i for s, i in zip(instructions, ids)]
        for k in range(images.shape[0]):
            slot = self._next
            self._next = (slot + 1) % self.capacity
            if self._size < self.capacity:
                self._grow(self._size + 1)
                self._size += 1
            self._images[slot] = images[k]
            self._instr[slot] = ids[k]
            self._actions[slot] = actions[k]
            self._rewards[slot] = rewards[k]
            self._success[slot] = successes[k]
            self.total_added += 1

    def add(self, image: np.ndarray, instruction: str | int, action: np.ndarray, reward: float, success: bool = False) -> None:
        """Add one episode (ValueError and no change if it is bad)."""
        self.add_batch(np.asarray(image)[None], [instruction], np.asarray(action)[None], [reward], [success])

    @property
    def rewards(self) -> np.ndarray:
        """A copy of every stored reward, in storage-slot order (the order ``set_rewards`` takes)."""
        return self._rewards[: self._size].copy()

    def set_rewards(self, rewards: np.ndarray) -> None:
        """Replace every stored reward (storage-slot order), e.g. after the reward model changed."""
        rewards = np.asarray(rewards, dtype=np.float64).reshape(-1)
        if rewards.shape != (self._size,):
            raise ValueError(f"need {self._size} rewards (one per stored episode), got {rewards.shape[0]}")
        if not np.isfinite(rewards).all():
            raise ValueError("non-finite reward(s); rewards unchanged")
        self._rewards[: self._size] = rewards

    # --- reading ----------------------------------------------------------------------------------
    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """Uniform sample with replacement (deterministic given ``rng``)."""
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self._size, size=int(batch_size))
        return self._batch(idx)

    def _batch(self, idx: np.ndarray) -> Batch:
        ids = self._instr[idx]
        return Batch(
            images=self._images[idx], instruction_ids=ids, instructions=[self.vocab[i] for i in ids],
            actions=self._actions[idx], rewards=self._rewards[idx], successes=self._success[idx], indices=idx,
        )

    def _order(self) -> np.ndarray:
        """Slots from oldest to newest."""
        if self._size < self.capacity:
            return np.arange(self._size)
        return (self._next + np.arange(self.capacity)) % self.capacity

    def all(self) -> Batch:
        """Every stored episode, oldest first."""
        return self._batch(self._order())

    # --- persistence ------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write one .npz (atomic replace) in storage order, so a resumed run samples the same episodes."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        o = np.arange(self._size)
        meta = dict(capacity=self.capacity, max_bytes=self.max_bytes, image_shape=list(self.image_shape),
                    action_dim=self.action_dim, total_added=self.total_added, next=self._next, format=1)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(
                    fh, images=self._images[o], instruction_ids=self._instr[o], actions=self._actions[o],
                    rewards=self._rewards[o], successes=self._success[o],
                    vocab=np.array(self.vocab, dtype=str) if self.vocab else np.zeros(0, dtype="<U1"),
                    meta=np.array(json.dumps(meta)),
                )
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ReplayBuffer":
        """Rebuild a buffer saved by :meth:`save` (same bound, vocabulary, contents and FIFO order)."""
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            buf = cls(capacity=meta["capacity"], max_bytes=None, image_shape=tuple(meta["image_shape"]),
                      action_dim=meta["action_dim"], instructions=[str(s) for s in z["vocab"]])
            buf.max_bytes = meta["max_bytes"]
            n = len(z["rewards"])
            buf._grow(n)
            buf._images[:n] = z["images"]
            buf._instr[:n] = z["instruction_ids"]
            buf._actions[:n] = z["actions"]
            buf._rewards[:n] = z["rewards"]
            buf._success[:n] = z["successes"]
        buf._size = n
        buf._next = int(meta["next"])
        buf.total_added = int(meta["total_added"])
        return buf
