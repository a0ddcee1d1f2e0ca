"""Named tasks (the registry) and reward machines in the published text format."""

from deepqsq.tasks.registry import TASKS, TaskSpec, get_task
from deepqsq.tasks.reward_machine import RewardMachine

__all__ = ["TASKS", "RewardMachine", "TaskSpec", "get_task"]
