"""The embedded product MDP (Definition 4): task, single env wrapper, batched product."""

from deepqsq.product.batched import BatchedProduct, ProductStep
from deepqsq.product.env import ProductEnv
from deepqsq.product.task import Task

__all__ = ["BatchedProduct", "ProductEnv", "ProductStep", "Task"]
