"""config/diagnostic_aggregator.yaml read as diagnostic_aggregator's GenericAnalyzer reads it."""

from pathlib import Path

import yaml

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'diagnostic_aggregator.yaml'


def analyzers():
    """Return {key: analyzer parameters} of the aggregator's (node ``analyzers``) file."""
    parameters = yaml.safe_load(CONFIG.read_text())['analyzers']['ros__parameters']
    return {key: value for key, value in parameters.items() if isinstance(value, dict)}


def matching(name):
    """Return the analyzers a status name falls to: GenericAnalyzer's rules, case and all."""
    found = []
    for key, analyzer in analyzers().items():
        if any(name.startswith(s) for s in analyzer.get('startswith', [])) or \
                any(s in name for s in analyzer.get('contains', [])) or \
                name in analyzer.get('name', []):
            found.append(key)
    return found
