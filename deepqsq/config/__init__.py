"""One validated configuration tree (frozen dataclasses) loaded from YAML."""

from deepqsq.config.loader import apply_overrides, dump_yaml, from_dict, load_config, to_dict
from deepqsq.config.schema import (
    AgentConfig,
    Config,
    DQNConfig,
    EnvConfig,
    ExploreConfig,
    QuantumConfig,
    SafetyConfig,
    TaskConfig,
    TrainConfig,
)

__all__ = [
    "AgentConfig",
    "Config",
    "DQNConfig",
    "EnvConfig",
    "ExploreConfig",
    "QuantumConfig",
    "SafetyConfig",
    "TaskConfig",
    "TrainConfig",
    "apply_overrides",
    "dump_yaml",
    "from_dict",
    "load_config",
    "to_dict",
]
