"""The type system: message definitions as rosbag2 writes them, RIHS01 type hashes, and the
message classes, all from the interface packages installed in the ament index (no rclpy)."""

from __future__ import annotations

import importlib
import json
import re
from pathlib import Path
from typing import Any

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from cell_bag.errors import UnknownTypeError
from cell_bag.layout import SEPARATOR


def _split_type(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownTypeError(f'{type_name!r} is not a message type name (pkg/msg/Type)')
    return parts[0], parts[1], parts[2]


def _interface_file(type_name: str, suffix: str) -> Path:
    package, kind, name = _split_type(type_name)
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError) as error:
        raise UnknownTypeError(f'unknown message type {type_name!r}: package {package!r} is not installed') from error
    path = share / kind / f'{name}{suffix}'
    if not path.is_file():
        raise UnknownTypeError(f'unknown message type {type_name!r}: no {path}')
    return path


def _action_part(type_name: str) -> tuple[str, str, str] | None:
    """(package, action, part) of one of an action's messages (``pkg/action/Fibonacci_Feedback``:
    part Goal, Result, Feedback, or FeedbackMessage, what an action's feedback topic carries)."""
    package, kind, name = _split_type(type_name)
    if kind != 'action':
        return None
    action, _, part = name.rpartition('_')
    if not action or part not in ('Goal', 'Result', 'Feedback', 'FeedbackMessage'):
        raise UnknownTypeError(f'{type_name!r} is not one of an action\'s messages (Goal, Result, Feedback, '
                               'FeedbackMessage)')
    return package, action, part


def _msg_text(type_name: str) -> str:
    """A message type's .msg text as installed. An action's messages have no .msg file: theirs is
    the section of the .action file, and a FeedbackMessage is the goal id and the feedback (as
    rosidl makes it)."""
    action = _action_part(type_name)
    if action is None:
        return _interface_file(type_name, '.msg').read_bytes().decode()
    package, name, part = action
    if part == 'FeedbackMessage':  # its Feedback dependency reads the .action file
        return f'unique_identifier_msgs/UUID goal_id\n{package}/action/{name}_Feedback feedback\n'
    text = _interface_file(f'{package}/action/{name}', '.action').read_bytes().decode()
    sections = re.split(r'^---[ \t]*\r?\n', text, flags=re.MULTILINE)
    if len(sections) != 3:
        raise UnknownTypeError(f'unknown message type {type_name!r}: its .action file has not 3 sections')
    return sections[('Goal', 'Result', 'Feedback').index(part)]


def type_hash(type_name: str) -> str:
    """The type's RIHS01 hash, from its installed type description (an action's messages: the action's)."""
    action = _action_part(type_name)
    described = type_name if action is None else f'{action[0]}/action/{action[1]}'
    description = json.loads(_interface_file(described, '.json').read_text())
    for entry in description.get('type_hashes', []):
        if entry.get('type_name') == '/'.join(_split_type(type_name)):
            return str(entry['hash_string'])
    raise UnknownTypeError(f'no type hash for {type_name!r} in its type description')


# A field's type in a .msg text ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), the expression rosbag2 uses.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVE_TYPES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})


def _msg_dependencies(text: str, package: str) -> list[str]:
    """The types a .msg text's fields name, as written (a bare name is of the same package), sorted.

    >>> _msg_dependencies('wstring name\\nstring<=8 tag\\nuint8[4] raw\\nPoint[] points\\n', 'geometry_msgs')
    ['geometry_msgs/Point']
    """
    found = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name not in _PRIMITIVE_TYPES:
            found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a type, as rosbag2 Jazzy writes it (its
    LocalMessageDefinitionSource): the type's .msg text, then each type it depends on, depth first,
    siblings sorted, each once, as a newline, a line of 80 ``=``, ``MSG: <name as written>`` and its
    .msg text. rosbag2 Jazzy finds no .msg for an action's feedback topic and writes an empty
    schema of encoding "unknown", which makes rosbags refuse the whole bag; we write the
    FeedbackMessage's definition from the .action file instead."""
    seen: set[str] = set()

    def text_with_dependencies(name: str) -> str:
        text = _msg_text(name)
        for dependency in _msg_dependencies(text, _split_type(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                text += f'\n{SEPARATOR}\nMSG: {dependency}\n' + text_with_dependencies(dependency)
        return text

    return text_with_dependencies(type_name)


def get_message(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (what rosidl_runtime_py.utilities.get_message does;
    that package is not among the wheels here), or of one of an action's messages such as
    ``pkg/action/Fibonacci_FeedbackMessage``, which rosidl keeps inside the action's class."""
    package, kind, name = type_name.split('/')
    module = importlib.import_module(f'{package}.{kind}')
    if kind == 'action' and not hasattr(module, name):
        action, _, part = name.rpartition('_')
        action_class = getattr(module, action)
        return getattr(action_class, part, None) or getattr(action_class.Impl, part)
    return getattr(module, name)
