"""The embedded product MDP (Definition 4): the task, the single-run gymnasium wrapper
and the batched product as a gymnasium ``VectorEnv``.
"""

from deepqsq.product.env import ProductEnv
from deepqsq.product.task import Task
from deepqsq.product.vector_env import ProductVectorEnv

__all__ = ["ProductEnv", "ProductVectorEnv", "Task"]
