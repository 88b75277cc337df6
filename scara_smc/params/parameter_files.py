"""ROS parameter files read as rcl reads them (rcl_yaml_param_parser's typing of plain
scalars, its merging of repeated sections), within stated bounds: any file that is not a
parameter file is a one-line ParameterError."""
from __future__ import annotations

import copy
import re
import stat
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import yaml

from scara_smc.params.errors import ParameterError

# --- YAML as rcl reads it --------------------------------------------------------------------
# rcl_yaml_param_parser types a plain (unquoted) scalar itself: one of these words is a bool,
# then what strtol reads whole is an integer, then what strtod reads whole is a double, else
# a string; a quoted scalar is always a string. PyYAML's YAML 1.1 rules differ (1e-3 and
# 1.0e308 are strings there, 'yes' a bool in both).
_RCL_TRUE = ('Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON')
_RCL_FALSE = ('N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF')
_INTEGER = re.compile(r'[-+]?[0-9]+')
_DOUBLE = re.compile(r'[-+]?(([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?|inf|infinity|nan)',
                     re.IGNORECASE)
_PLAIN = 'tag:scara_smc,2026:rcl-plain'


# Bounds of what a parameter file may be, checked before and while it is parsed: a 1 MiB
# file is about 30000 parameters; deeper nesting than this is no parameter file; aliases are
# refused (an alias bomb of a few hundred bytes expands to gigabytes).
MAX_PARAMETER_FILE_BYTES = 1 << 20
MAX_YAML_DEPTH = 32
# rcl stores integers as int64
INT64 = (-(1 << 63), (1 << 63) - 1)


class RclLoader(yaml.SafeLoader):
    """A YAML loader that types plain scalars as rcl does (see above), with no aliases and
    at most MAX_YAML_DEPTH levels of nesting."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, 'YAML aliases (*name) are not '
                                              'taken in parameter files', event.start_mark)
        self._depth = getattr(self, '_depth', 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f'nested deeper than {MAX_YAML_DEPTH} levels',
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        """A key given twice in one mapping: two mappings are merged, the later values
        winning, as rcl adds a repeated node section's (or namespace's) parameters to the
        same node; a value given twice is refused, naming the key and both lines (rcl would
        keep the later one silently: almost always a value edited in one place and not the
        other)."""
        mapping: dict = {}
        lines: dict = {}
        for key_node, value_node in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, (list, dict)):
                raise yaml.constructor.ConstructorError(
                    None, None, 'a list or a mapping as a key', key_node.start_mark)
            value = self.construct_object(value_node, deep=True)
            if key in mapping and not (isinstance(mapping[key], dict)
                                       and isinstance(value, dict)):
                raise yaml.constructor.ConstructorError(
                    None, None, f"'{key}' is given twice in one mapping (lines {lines[key]} and "
                    f'{key_node.start_mark.line + 1}): keep one', key_node.start_mark)
            if key in mapping:
                value = _merged(mapping[key], value)
            mapping[key] = value
            lines[key] = key_node.start_mark.line + 1
        return mapping


def _merged(first: dict, later: dict) -> dict:
    """``first`` updated by ``later``, nested mappings merged the same way."""
    merged = dict(first)
    for key, value in later.items():
        merged[key] = (_merged(merged[key], value) if isinstance(merged.get(key), dict)
                       and isinstance(value, dict) else value)
    return merged


RclLoader.yaml_implicit_resolvers = {}
RclLoader.add_implicit_resolver(_PLAIN, re.compile(r'.*', re.DOTALL), None)


def _rcl_scalar(loader: RclLoader, node: yaml.ScalarNode) -> Any:
    text = loader.construct_scalar(node)
    if text in _RCL_TRUE:
        return True
    if text in _RCL_FALSE:
        return False
    if _INTEGER.fullmatch(text):
        if len(text) > 20 or not INT64[0] <= int(text) <= INT64[1]:
            raise yaml.constructor.ConstructorError(
                None, None, f'integer {text[:30]}{"..." if len(text) > 30 else ""} is beyond '
                '64 bits', node.start_mark)
        return int(text)
    if _DOUBLE.fullmatch(text):
        return float(text)
    return text


RclLoader.add_constructor(_PLAIN, _rcl_scalar)


def load_yaml(text: str, what: str) -> Any:
    """``text`` read as rcl reads YAML; ParameterError in one line naming ``what``."""
    try:
        return yaml.load(text, Loader=RclLoader)  # noqa: S506 (a SafeLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        raise ParameterError(f'{what}: not valid YAML: {error.problem or error}{where}') from None
    except yaml.YAMLError as error:
        raise ParameterError(f'{what}: not valid YAML: {" ".join(str(error).split())}') from None
    except RecursionError:
        raise ParameterError(f'{what}: a recursive YAML alias') from None


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested parameter dicts to dotted names, as ROS reads a parameter file."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Values of a ROS parameter file, per section (``/**`` and node names), flattened.

    Read as rcl reads it (RclLoader); anything that is not a parameter file (missing, a
    folder, binary, broken YAML, not a mapping of sections) is a one-line ParameterError."""
    try:
        info = Path(path).stat()
    except OSError as error:
        raise ParameterError(f'{path}: {error.strerror}') from None
    if stat.S_ISDIR(info.st_mode):
        raise ParameterError(f'{path}: a folder, not a parameter file')
    if not stat.S_ISREG(info.st_mode):  # a FIFO would block, /dev/zero never end
        raise ParameterError(f'{path}: not a regular file')
    if info.st_size > MAX_PARAMETER_FILE_BYTES:
        raise ParameterError(f'{path}: {info.st_size} bytes; a parameter file may have at '
                             f'most {MAX_PARAMETER_FILE_BYTES}')
    return copy.deepcopy(_parameter_file(str(path), info.st_mtime_ns, info.st_size))


@lru_cache(maxsize=64)
def _parameter_file(path: str, mtime_ns: int, size: int) -> dict[str, dict[str, Any]]:
    """read_parameter_file's parse, once per version of a file (callers get copies)."""
    try:
        with open(path, 'rb') as stream:
            text = stream.read(MAX_PARAMETER_FILE_BYTES + 1).decode()
    except UnicodeDecodeError:
        raise ParameterError(f'{path}: not a text file') from None
    except OSError as error:
        raise ParameterError(f'{path}: {error.strerror}') from None
    raw = load_yaml(text, str(path))
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ParameterError(f'{path}: not a parameter file (the top level is a '
                             f'{type(raw).__name__}, not node sections)')
    sections: dict[str, dict[str, Any]] = {}
    for section, body in raw.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ParameterError(f"{path}: section '{section}' has no ros__parameters")
        if not isinstance(body['ros__parameters'], Mapping):
            raise ParameterError(f"{path}: section '{section}': ros__parameters is not a "
                                 'mapping of names to values')
        key = '/**' if section in ('/**', '**') else str(section).lstrip('/')
        # two spellings of one section ('/**' and '**'): one section, as rcl reads them
        sections[key] = {**sections.get(key, {}), **flatten(body['ros__parameters'])}
    return sections
