"""The diagnostic aggregator's analyzers: every status the stack sends falls to one of them."""

from crossstrip_ros.nodes.diagnostic_names import diagnostic_name
from crossstrip_testing.diagnostic_config import analyzers, CONFIG, matching
import pytest
import yaml


class Named:
    def __init__(self, fully_qualified_name):
        self.fully_qualified_name = fully_qualified_name

    def get_fully_qualified_name(self):
        return self.fully_qualified_name


def test_the_file_is_a_parameter_file_of_generic_analyzers():
    tree = yaml.safe_load(CONFIG.read_text())
    assert list(tree) == ['analyzers'] and isinstance(tree['analyzers']['ros__parameters'], dict)
    for key, analyzer in analyzers().items():
        assert analyzer['type'] == 'diagnostic_aggregator/GenericAnalyzer', key
        assert analyzer['path'] and (analyzer.get('contains') or analyzer.get('startswith'))
    assert analyzers()['servo']['timeout'] < 0        # an idle servo never goes stale


@pytest.mark.parametrize('node, part, analyzer', [
    ('/crossstrip_driver', 'q1', 'driver'), ('/crossstrip_driver', 'bus', 'driver'),
    ('/left/crossstrip_driver', 'q2', 'driver'), ('/crossstrip_trajectory', 'servo', 'servo'),
    ('/right/crossstrip_trajectory', 'servo', 'servo')])
def test_each_status_name_falls_to_its_analyzer_alone(node, part, analyzer):
    name = diagnostic_name(Named(node), part)
    assert name == f'{node[1:]}: {part}'
    assert matching(name) == [analyzer]
