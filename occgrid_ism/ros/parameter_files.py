"""
ROS 2 parameter files read without a node: the sections that apply to a node, flattened.

The rules are rcl's: a section key names a node by its fully qualified name, with ``*`` for one
name token (or part of one) and ``**`` for any number of tokens; a key without a leading slash is
absolute, and nested keys above a node's ``ros__parameters`` are namespaces (``robot1:
{ism_mapper: {ros__parameters: ...}}`` is ``/robot1/ism_mapper``). :class:`FileParameters` then
checks the values as rclpy's declarations would, so a parameter file read offline
(``map_from_bag``) is refused where the node would refuse it.
"""

import re

from occgrid_ism.ros.parameters import ParameterError
from rclpy.parameter import Parameter
import yaml

__all__ = ['load_parameters', 'section_matches', 'node_sections', 'parameter_file_paths',
           'file_sections', 'FileParameters', 'flatten_parameters', 'ParameterFileError',
           'NODE_PARAMETERS']

#: Parameters every rclpy node declares, which a mapper's parameter file may set.
NODE_PARAMETERS = ('use_sim_time', 'start_type_description_service')


class ParameterFileError(Exception):
    """A parameter file that cannot be read or is not YAML; the message names it."""


def _one_line(exc):
    text = ' '.join(str(exc).split())
    return text or type(exc).__name__


def _join(namespace, node):
    return f'{namespace.rstrip("/")}/{node}'


def section_matches(key, fqn):
    """
    Whether parameter-file section ``key`` applies to the node ``fqn`` (``/ns/name``).

    As rcl: a key without a leading slash is absolute (``ism_mapper`` is ``/ism_mapper``),
    ``*`` stands for one name token or part of one, ``**`` for any number of tokens.
    """
    pattern = ''
    for token in key.strip('/').split('/'):
        if token == '**':
            pattern += '(/[^/]+)*'
        else:
            pattern += '/' + re.escape(token).replace(r'\*', '[^/]*')
    return re.fullmatch(pattern, fqn) is not None


def node_sections(content, path='parameter file'):
    """
    Yield ``(key, ros__parameters)`` of each node section of a parameter file's YAML content.

    As rcl reads a file: keys above ``ros__parameters`` are joined with ``/`` (a namespace
    and the node's name, or wildcards). Raises ParameterError for a file of another shape.
    """
    if content is None:
        return
    if not isinstance(content, dict):
        raise ParameterError(f'parameter file {path}: expected node names, each with '
                             'ros__parameters')
    yield from _sections(content, '', path)


def _sections(mapping, prefix, path):
    for key, section in mapping.items():
        name = f'{prefix.rstrip("/")}/{key}' if prefix else str(key)
        if isinstance(section, dict) and 'ros__parameters' in section:
            parameters = section['ros__parameters']
            if not isinstance(parameters, dict):
                raise ParameterError(f'parameter file {path}: section {name!r} has no '
                                     'ros__parameters mapping')
            yield name, parameters
        elif isinstance(section, dict) and section:
            yield from _sections(section, name, path)        # a namespace above the node
        else:
            raise ParameterError(f'parameter file {path}: section {name!r} has no '
                                 'ros__parameters mapping')


def _read_yaml(path):
    try:
        with open(path) as f:
            return yaml.safe_load(f)
    except OSError as exc:
        raise ParameterFileError(f'parameter file {path}: cannot be read ({exc.strerror})') \
            from None
    except yaml.YAMLError as exc:
        raise ParameterFileError(f'parameter file {path}: not valid YAML ({_one_line(exc)})') \
            from None


#: ``--ros-args`` options that take a value (rcl's), besides ``--params-file``.
_ROS_OPTIONS_WITH_VALUE = ('-r', '--remap', '-p', '--param', '--log-level', '--log-config-file',
                           '--log-file-name', '-e', '--enclave')


def parameter_file_paths(arguments):
    """
    Return the ``--params-file`` paths of the ``--ros-args`` sections of ``arguments``, in order.

    A section runs from ``--ros-args`` to ``--`` or the end, as rcl parses a command line; a
    ``--params-file`` outside one is not rcl's and is left out.
    """
    paths = []
    inside = False
    k = 0
    arguments = list(arguments or ())
    while k < len(arguments):
        item = arguments[k]
        if item == '--ros-args':
            inside = True
        elif item == '--':
            inside = False
        elif inside and item == '--params-file' and k + 1 < len(arguments):
            paths.append(arguments[k + 1])
            k += 1
        elif inside and item in _ROS_OPTIONS_WITH_VALUE:
            k += 1
        k += 1
    return paths


def file_sections(path, fqn):
    """
    Return ``(matching, keys)`` of a parameter file for the node ``fqn``: section keys that apply.

    ``matching`` lists ``(key, ros__parameters)`` of the sections that apply to the node, in the
    file's order; ``keys`` every section key of the file.
    """
    sections = list(node_sections(_read_yaml(path), path))
    return ([(key, values) for key, values in sections if section_matches(key, fqn)],
            [key for key, _ in sections])


def load_parameters(files, overrides=(), node='ism_mapper', namespace='/'):
    """
    Return the flat parameters of one node from ROS 2 parameter files and overrides.

    Parameters
    ----------
    files : list of str
        Parameter files, applied in order; in each, every section naming the node (its name,
        ``/ns/name``, or a wildcard such as ``/**``) applies in the order of the file.
    overrides : list of str
        ``NAME:=VALUE`` (VALUE in YAML, as ``-p`` of ``--ros-args``), applied after the files.
    node, namespace : str
        The node whose sections apply.

    Returns
    -------
    dict
        ``{dotted name: value}``.

    Raises
    ------
    ParameterFileError
        For a file that cannot be read or is not YAML.
    ParameterError
        For a file without a section of the node, or a malformed override.

    """
    fqn = _join(namespace, node)
    values = {}
    sections = []
    matched = False
    for path in files:
        matching, keys = file_sections(path, fqn)
        sections.extend(keys)
        for _, parameters in matching:
            matched = True
            values.update(flatten_parameters(parameters))
    if files and not matched:
        raise ParameterError(f'parameter file(s) {", ".join(files)}: no section for node {fqn} '
                             f'(sections: {", ".join(sections) or "none"}); see --node')
    for item in overrides:
        name, sep, text = item.partition(':=')
        try:
            value = yaml.safe_load(text) if sep and name else None
        except yaml.YAMLError:
            value = None
        if value is None:
            raise ParameterError(f'parameter override {item!r}: expected NAME:=VALUE')
        values[name] = value
    return values


class FileParameters:
    """
    A ``declare`` over the parameters of one node in a ROS 2 parameter file.

    It applies what rclpy's declaration does for the mapper's parameters: the default for a
    missing one, the type of the default (an integer is accepted for a float), and the
    declared range; unknown parameters are refused, so a typo does not pass silently.

    Parameters
    ----------
    values : dict
        The node's ``ros__parameters``, nested as in the file.

    """

    def __init__(self, values):
        self.values = dict(flatten_parameters(values or {}))
        self.declared = set()

    def __call__(self, name, default, description, lo=None, hi=None):
        """Return the value of ``name`` (or ``default``), checked like a declaration."""
        self.declared.add(name)
        if name not in self.values:
            return None if isinstance(default, Parameter.Type) else default
        value = self.values[name]
        if isinstance(default, Parameter.Type):      # a typed declaration without a default
            ok = isinstance(value, list) and all(isinstance(v, str) for v in value)
        elif isinstance(default, bool) or isinstance(value, bool):
            ok = isinstance(value, bool) and isinstance(default, bool)
        elif isinstance(default, float):
            ok = isinstance(value, (int, float))
            value = float(value) if ok else value
        elif isinstance(default, int):
            ok = isinstance(value, int)
        elif isinstance(default, str):
            ok = isinstance(value, str)
        else:
            ok = isinstance(value, list) and all(
                isinstance(v, type(default[0])) or (isinstance(default[0], float) and
                                                    isinstance(v, int)) for v in value)
            value = [float(v) for v in value] if ok and isinstance(default[0], float) else value
        if not ok:
            raise ParameterError(f'parameter {name!r} is {value!r}; allowed: a value of the '
                                 f'type of {default!r}')
        if lo is not None and not lo <= value <= hi:
            raise ParameterError(f'parameter {name!r} is {value!r}; allowed: [{lo}, {hi}]')
        return value

    def unknown(self):
        """Return the names in the file that no declaration asked for."""
        return sorted(set(self.values) - self.declared)


def flatten_parameters(values, prefix=''):
    """Yield ``(dotted name, value)`` of nested ``ros__parameters`` (``sensors.a.topic``)."""
    for key, value in values.items():
        if isinstance(value, dict):
            yield from flatten_parameters(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}', value
