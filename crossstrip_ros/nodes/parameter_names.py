"""
Parameters given to a node that it does not declare: a misspelt name must not pass unseen.

rclpy keeps the overrides of undeclared names and says nothing: ``can_interfce`` in a YAML
file would leave the driver on the default interface. :func:`unknown_parameters` reads what
the command line gives a node -- ``-p name:=value`` and the sections of ``--params-file`` files
that name the node -- and returns each name the node does not declare, with the nearest
declared name. Wildcard sections (``/**``) are shared by every node of a stack (the robot's
parameters in config/crossstrip.yaml, calibrate's YAML): a driver started alone with one must
take ``length`` (the kinematics' and trajectory's), so their names are judged against every
crossstrip_ros node's parameters, and ``lenght`` there is still found.
"""

import difflib
from typing import NamedTuple

import yaml

STACK = 'any crossstrip_ros node'
# rclpy declares these on every node.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')


class Unknown(NamedTuple):
    """A parameter given that nothing declares: whose, where and the nearest valid name."""

    node: str           # the node whose unknown_parameters mode decides
    name: str
    where: str          # '-p' or the file's path
    nearest: str
    judged_by: str      # the node it is not a parameter of, or STACK (a wildcard section)


def stack_specs():
    """Return the ParameterSpecs of every node of the stack, in order (imported when asked)."""
    from crossstrip_ros.nodes import driver_node, kinematics_node, tracker_node, \
        trajectory_node
    return driver_node.PARAMETERS + kinematics_node.PARAMETERS + trajectory_node.PARAMETERS \
        + tracker_node.PARAMETERS


def stack_parameters():
    """Return the names every node of the stack declares (imported only when asked)."""
    from crossstrip_ros.nodes.parameters import UNKNOWN_PARAMETERS
    specs = stack_specs() + (UNKNOWN_PARAMETERS,)
    return {spec.name for spec in specs} | set(RCLPY_PARAMETERS)


def params_file_problem(argv):
    """
    Return why a ``--params-file`` of the command line cannot be read ('' if each can).

    Judged before rclpy starts: rcl's own refusal is a traceback of an RCLError, and its
    words name neither the line nor what to fix.
    """
    tokens = ros_arguments(argv)
    for flag, path in zip(tokens, tokens[1:] + [None]):
        if flag != '--params-file':
            continue
        if path is None:
            return '--params-file needs a file name'
        try:
            with open(path) as handle:
                yaml.safe_load(handle)
        except FileNotFoundError:
            return f'--params-file {path}: no such file'
        except OSError as error:
            return f'--params-file {path}: {error.strerror}'
        except yaml.YAMLError as error:
            mark = getattr(error, 'problem_mark', None)
            where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
            problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
            return f'--params-file {path} is not YAML: {problem}{where}'
    return ''


def rcl_refusal(error):
    """Return the words of rcl's refusal of the command line, without its source locations."""
    text = str(error).split(', at /')[0].strip()
    return text.replace('failed to initialize rcl: ', '') or type(error).__name__


def ros_arguments(argv):
    """Return the tokens of every ``--ros-args`` block of ``argv`` (up to ``--`` or the end)."""
    tokens, inside = [], False
    for token in argv[1:]:
        if token == '--ros-args':
            inside = True
        elif token == '--':
            inside = False
        elif inside:
            tokens.append(token)
    return tokens


def given_parameters(argv):
    """Return (the -p names, the --params-file paths) of the command line, in order."""
    tokens = ros_arguments(argv)
    names, files = [], []
    for flag, value in zip(tokens, tokens[1:] + ['']):
        if flag in ('-p', '--param') and ':=' in value:
            names.append(value.split(':=', 1)[0])
        elif flag == '--params-file':
            files.append(value)
    return names, files


def _sections(tree, path=''):
    """Yield (node path, ros__parameters dict) of a parameter file's tree (nested namespaces)."""
    if not isinstance(tree, dict):
        return
    for key, value in tree.items():
        if not isinstance(value, dict):
            continue
        here = f'{path}/{str(key).strip("/")}' if path else '/' + str(key).strip('/')
        if 'ros__parameters' in value:
            yield here, value['ros__parameters'] or {}
        else:
            yield from _sections(value, here)


def _flat(parameters, prefix=''):
    """Return the parameter names of a ros__parameters dict (nested dicts joined by dots)."""
    names = []
    for key, value in parameters.items():
        name = f'{prefix}{key}'
        names += _flat(value, name + '.') if isinstance(value, dict) else [name]
    return names


def _tree(path):
    with open(path) as stream:
        return yaml.safe_load(stream) or {}


def file_parameters(path, node_name, fully_qualified_name):
    """Return the parameter names a file's own sections give the node (wildcards left out)."""
    names = []
    for section, parameters in _sections(_tree(path)):
        if '*' not in section and section in (fully_qualified_name, '/' + node_name):
            names += _flat(parameters)
    return names


def wildcard_parameters(path):
    """Return the parameter names of a file's wildcard sections (``/**``, ``/**/name``)."""
    names = []
    for section, parameters in _sections(_tree(path)):
        if '*' in section:
            names += [name for name in _flat(parameters) if name not in names]
    return names


def unknown_parameters(argv, nodes, stack=stack_parameters):
    """
    Return the :class:`Unknown` parameters of the command line, in the order given.

    ``nodes`` are (name, fully qualified name, declared names) of the process's nodes. A ``-p``
    name is given to every node of the process: unknown only if none declares it. A wildcard
    section's name is unknown if no node of the process and none of the stack (``stack()``)
    declares it.
    """
    if not nodes:
        return []
    names, files = given_parameters(argv)
    unknown = []
    everyone = set().union(*(declared for _, _, declared in nodes))
    first = nodes[0][0]
    for name in names:
        if name not in everyone and not name.startswith('qos_overrides.'):
            unknown.append(Unknown(first, name, '-p', nearest_name(name, everyone), first))
    stack_names = None
    for path in files:
        for node_name, fully_qualified_name, declared in nodes:
            for name in file_parameters(path, node_name, fully_qualified_name):
                if name not in declared and not name.startswith('qos_overrides.'):
                    unknown.append(Unknown(node_name, name, path, nearest_name(name, declared),
                                           node_name))
        for name in wildcard_parameters(path):
            if name in everyone or name.startswith('qos_overrides.'):
                continue
            stack_names = stack() if stack_names is None else stack_names
            if name not in stack_names:
                unknown.append(Unknown(first, name, path, nearest_name(name, stack_names), STACK))
    return unknown


def nearest_name(name, declared):
    """Return the declared name nearest to ``name`` ('' when none is near)."""
    nearest = difflib.get_close_matches(name, sorted(declared), n=1, cutoff=0.6)
    return nearest[0] if nearest else ''


def describe(unknown):
    """Return one line naming an unknown parameter and the nearest valid name."""
    hint = f'; did you mean {unknown.nearest}?' if unknown.nearest \
        else '; see --help for its parameters'
    where = f'{unknown.where}, a /** section' if unknown.judged_by == STACK else unknown.where
    return (f'parameter {unknown.name} ({where}) is not a parameter of {unknown.judged_by}'
            f'{hint} (unknown_parameters:=warn only warns, for files shared by several nodes)')
