"""The robot's brain: learning classifier systems and the architectures built of them.

Imports numpy only (and the dependency-free ``contract``); see ``docs/architecture.md``.
"""

from controllers.architectures import ARCHITECTURES, Architecture, build, from_dict
from controllers.base import Controller, Decision, ModuleSpec, Proposal
from controllers.lcs import ClassifierSystem
from controllers.lcs_config import LCSConfig
from controllers.learner import KINDS, Learner, learner_from_dict, make_learner
from controllers.policies import FixedController, RandomController
from controllers.rules import Rule
from controllers.ruleset import RuleSet, ruleset_from_dict, ruleset_to_dict
from controllers.xcs import XCSClassifierSystem
from controllers.xcs_config import XCSConfig

__all__ = [
    "ARCHITECTURES",
    "KINDS",
    "Architecture",
    "ClassifierSystem",
    "Controller",
    "Decision",
    "FixedController",
    "LCSConfig",
    "Learner",
    "ModuleSpec",
    "Proposal",
    "RandomController",
    "Rule",
    "RuleSet",
    "XCSClassifierSystem",
    "XCSConfig",
    "build",
    "from_dict",
    "learner_from_dict",
    "make_learner",
    "ruleset_from_dict",
    "ruleset_to_dict",
]
