"""
Parameters given to a node that it does not declare: a misspelt name must not pass unseen.

rclpy keeps the overrides of undeclared names and says nothing: ``can_interfce`` in a YAML
file would leave the driver on the default interface. :func:`unknown_parameters` reads what
the command line gives a node -- ``-p name:=value`` and the sections of ``--params-file`` files
that name the node -- and returns each name the node does not declare, with the nearest
declared name. Wildcard sections (``/**``) are shared by every node of a stack (the robot's
parameters in config/crossstrip.yaml), so their names are not judged.
"""

import difflib

import yaml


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


def file_parameters(path, node_name, fully_qualified_name):
    """Return the parameter names a file's own sections give the node (wildcards left out)."""
    with open(path) as stream:
        tree = yaml.safe_load(stream) or {}
    names = []
    for section, parameters in _sections(tree):
        if '*' in section:
            continue
        if section in (fully_qualified_name, '/' + node_name):
            names += _flat(parameters)
    return names


def unknown_parameters(argv, nodes):
    """
    Return [(node name, parameter, where, nearest declared name or '')] of what is unknown.

    ``nodes`` are (name, fully qualified name, declared names) of the process's nodes. A ``-p``
    name is given to every node of the process: unknown only if none declares it. ``where``
    says where the name was given (``-p`` or the file's path).
    """
    names, files = given_parameters(argv)
    unknown = []
    everyone = set().union(*(declared for _, _, declared in nodes)) if nodes else set()
    for name in names:
        if name not in everyone and nodes and not name.startswith('qos_overrides.'):
            unknown.append((nodes[0][0], name, '-p', _nearest(name, everyone)))
    for node_name, fully_qualified_name, declared in nodes:
        for path in files:
            for name in file_parameters(path, node_name, fully_qualified_name):
                if name not in declared and not name.startswith('qos_overrides.'):
                    unknown.append((node_name, name, path, _nearest(name, declared)))
    return unknown


def _nearest(name, declared):
    nearest = difflib.get_close_matches(name, sorted(declared), n=1, cutoff=0.6)
    return nearest[0] if nearest else ''


def describe(unknown):
    """Return one line naming an unknown parameter and the nearest valid name."""
    node_name, name, where, nearest = unknown
    hint = f'; did you mean {nearest}?' if nearest else '; see --help for its parameters'
    return (f'parameter {name} ({where}) is not a parameter of {node_name}{hint} '
            f'(unknown_parameters:=warn only warns, for files shared by several nodes)')
