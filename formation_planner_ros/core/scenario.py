"""Scenario YAML loader and validation (being written)."""


class ScenarioError(ValueError):
    """A scenario that cannot be planned: the message names file, field and problem."""


def load_scenario(path):
    """Load and validate a scenario YAML file."""
    raise NotImplementedError


def scenario_from_dict(data, source='<dict>'):
    """Build and validate a scenario from a parsed mapping."""
    raise NotImplementedError
