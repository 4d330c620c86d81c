"""
The complete message definition of a ROS 2 type, in rosbag2's ``ros2msg`` encoding.

rosbag2 stores with each MCAP schema the type's ``.msg`` text followed by every type it uses,
recursively, each after a line of 80 ``=`` and a line ``MSG: <package>/msg/<Type>``
(rosbag2's docs/message_definition_encoding.md): what Foxglove, the ``mcap`` tools and
``ros2 bag`` decode a recording with when they do not have the types installed. The ``.msg``
and ``.action`` files are found under ``share/<package>/`` of every prefix on
AMENT_PREFIX_PATH, and of this interpreter's prefix (the PyPI wheels install there).
"""

import os
import sys

DELIMITER = '=' * 80
PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                        'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
# What rosidl generates for an action's topics: the feedback as it goes on the wire.
_FEEDBACK_MESSAGE = 'unique_identifier_msgs/UUID goal_id\n{name}_Feedback feedback\n'


class DefinitionError(LookupError):
    """A type whose definition cannot be found (the message names it and where was looked)."""


def _prefixes():
    paths = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return paths + [sys.prefix]


def _interface_file(package, kind, name):
    for prefix in _prefixes():
        path = os.path.join(prefix, 'share', package, kind, name)
        if os.path.isfile(path):
            return path
    raise DefinitionError(f'no {package}/{kind}/{name} under share/ of {_prefixes()}')


def _split(type_name):
    """Return (package, kind, name) of 'pkg/msg/Name' (or 'pkg/Name': a message)."""
    parts = type_name.split('/')
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    if len(parts) == 3 and parts[1] in ('msg', 'srv', 'action'):
        return tuple(parts)
    raise DefinitionError(f"'{type_name}' is not a type name (package/msg/Name)")


def own_text(type_name):
    """Return the definition text of one type (no dependencies)."""
    package, kind, name = _split(type_name)
    if kind != 'action':
        return _read(_interface_file(package, kind, name + '.msg'))
    for suffix, section in (('_Goal', 0), ('_Result', 1), ('_Feedback', 2)):
        if name.endswith(suffix):
            action = _read(_interface_file(package, 'action', name[:-len(suffix)] + '.action'))
            return _sections(action)[section]
    if name.endswith('_FeedbackMessage'):
        return _FEEDBACK_MESSAGE.format(name=name[:-len('_FeedbackMessage')])
    raise DefinitionError(f'{type_name}: an action type this recorder does not know')


def _read(path):
    with open(path, encoding='utf-8') as text:
        return text.read()


def _sections(action):
    sections, current = [], []
    for line in action.splitlines():
        if line.strip() == '---':
            sections.append('\n'.join(current) + '\n')
            current = []
        else:
            current.append(line)
    sections.append('\n'.join(current) + '\n')
    if len(sections) != 3:
        raise DefinitionError('an .action file must have three sections (goal, result, '
                              'feedback)')
    return sections


def field_types(text, package, kind='msg'):
    """Return the full names of the non-primitive types a definition's fields use, in order."""
    used = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        words = line.split(None, 1)
        if len(words) < 2 or '=' in words[1]:
            continue                    # a constant (TYPE NAME=VALUE): always a primitive
        base = words[0].split('[', 1)[0].split('<=', 1)[0]
        if base in PRIMITIVES:
            continue
        if '/' in base:
            full = base if base.count('/') == 2 else base.replace('/', '/msg/', 1)
        else:
            full = f'{package}/{kind if kind == "action" else "msg"}/{base}'
        if full not in used:
            used.append(full)
    return used


def message_definition(type_name):
    """Return the complete ``ros2msg`` definition of ``type_name`` ('pkg/msg/Name')."""
    package, kind, _ = _split(type_name)
    top = own_text(type_name)
    parts, seen = [top.rstrip('\n')], {type_name}
    pending = field_types(top, package, kind)
    while pending:
        dependency = pending.pop(0)
        if dependency in seen:
            continue
        seen.add(dependency)
        text = own_text(dependency)
        parts.append(f'{DELIMITER}\nMSG: {dependency}\n{text.rstrip(chr(10))}')
        dep_package, dep_kind, _ = _split(dependency)
        pending += [t for t in field_types(text, dep_package, dep_kind) if t not in seen]
    return '\n'.join(parts) + '\n'
