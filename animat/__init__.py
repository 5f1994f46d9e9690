"""The application: CLI, presets of the paper's experiments, episode runner, tasks,
recording and reports. Nothing imports ``animat``."""

__version__ = "0.1.0"
