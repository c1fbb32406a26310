"""Gymnasium environments (one per task) and parallel episode execution."""
from .bandit import TaskEnv, register_all, score_records
from .pool import EpisodePool, Job, Result

register_all()

__all__ = ["TaskEnv", "EpisodePool", "Job", "Result", "register_all", "score_records"]
