"""Load a TOML spec into validated model objects (README, "Spec files").

Every problem is a :class:`~stabkit.errors.SpecError` naming the file, the
section and the field, and saying what was expected.
"""
from __future__ import annotations

import dataclasses
import hashlib
import sys
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ..errors import InputError, SpecError
from ..models import Brake, Device, Encoder, Motor
from .study import Scenario, build_controller, build_environment, build_operator, build_scenarios
from .report_table import ReportSweep, parse_report
from .schema import (AXES, COLLECTIONS, HARDWARE_FIELDS, REPORT_SECTION, REQUIRED_FIELDS, SECTIONS, TOP_LEVEL_STRINGS,
                     describe_value)

DEFAULT_SPEC_NAME = "rossa2013"
_MODEL_CLASSES = {"device": Device, "motor": Motor, "brake": Brake, "encoder": Encoder}


@dataclasses.dataclass(frozen=True)
class Spec:
    """A validated spec: the hardware as model objects plus the study tables.

    Attributes
    ----------
    name : str
        Short name (file stem), used for the default report file name.
    source : str
        Where it came from (a path, or ``<embedded rossa2013>``), for messages.
    sha256 : str
        Hash of the spec text, for the report's reproducibility footer.
    device : Device
    motor, brake, encoder : Motor, Brake, Encoder or None
        ``None`` for an absent section: no ``[brake]`` = active-only device,
        no ``[motor]`` = passive-only device, no ``[encoder]`` = ideal sensor.
    operators, environments, controllers : dict
        Named model objects built from ``[operators.NAME]`` etc.
    scenarios : dict of Scenario
        Named, runnable scenarios (references resolved).
    axis : str
        ``"rotary"`` (default) or ``"linear"``: how the report names the
        units (rad, N m, kg m^2 or m, N, kg); the numbers are the same.
    report_sweep : ReportSweep or None
        The sweep ``[report] sweep = {...}`` names for the report.
    tables : dict
        The parsed TOML as written (which fields were given, for the notes
        on defaults that ``stabkit simulate`` prints).
    """

    name: str
    source: str
    sha256: str
    title: str
    description: str
    device: Device
    motor: Motor | None = None
    brake: Brake | None = None
    encoder: Encoder | None = None
    operators: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    environments: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    controllers: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    scenarios: Mapping[str, Scenario] = dataclasses.field(default_factory=dict)
    axis: str = "rotary"
    report_sweep: ReportSweep | None = None
    tables: Mapping[str, Any] = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def scenario(self, name: str) -> Scenario:
        """The scenario ``name``.

        Parameters
        ----------
        name : str
            A key of ``[scenarios.NAME]``.

        Returns
        -------
        Scenario

        Raises
        ------
        SpecError
            Unknown name; the message lists the valid ones.
        """
        if name not in self.scenarios:
            valid = ", ".join(sorted(self.scenarios)) or "none: this spec defines no [scenarios.NAME]"
            raise SpecError(self.source, "scenarios", f"unknown scenario {name!r} (expected one of: {valid})")
        return self.scenarios[name]

    def replace_hardware(self, section: str, **values: Any) -> "Spec":
        """A copy with some fields of ``device``/``motor``/``brake``/``encoder`` changed.

        The CLI's hardware flags override the spec this way. Values are
        validated by the model class; its ``InputError`` names the field.

        Parameters
        ----------
        section : str
            ``"device"``, ``"motor"``, ``"brake"`` or ``"encoder"``.
        **values
            Fields of that model and their new values (a missing section is
            created from them).

        Returns
        -------
        Spec
            A new spec; this one is unchanged.
        """
        current = getattr(self, section)
        if current is None:
            model = _MODEL_CLASSES[section](**values)
        else:
            model = dataclasses.replace(current, **values)
        return dataclasses.replace(self, **{section: model})


def default_spec_text() -> str:
    """The embedded default bench (``analyses/rossa2013.toml``) as text.

    Returns
    -------
    str
        The TOML text.
    """
    return resources.files("stabkit").joinpath("data", f"{DEFAULT_SPEC_NAME}.toml").read_text("utf-8")


def load_default() -> Spec:
    """The paper's bench, embedded in the package.

    Returns
    -------
    Spec

    Examples
    --------
    >>> spec = load_default()
    >>> spec.device.T, spec.motor.tau_max
    (0.0002, 0.302)
    """
    return parse_spec(default_spec_text(), source=f"<embedded {DEFAULT_SPEC_NAME}>", name=DEFAULT_SPEC_NAME)


def load_spec(path: str | Path | None = None) -> Spec:
    """Load and validate a spec file; ``None`` gives the embedded default bench.

    Parameters
    ----------
    path : str or Path, optional
        A TOML spec file (see the README for the format).

    Returns
    -------
    Spec
        The hardware models and the named study tables.

    Raises
    ------
    SpecError
        Unreadable file, TOML syntax error, unknown section or key, missing
        or invalid value. The message names file, section and field.
    """
    if path is None:
        return load_default()
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise SpecError(str(p), "", "file not found") from None
    except IsADirectoryError:
        raise SpecError(str(p), "", "is a directory, expected a TOML file") from None
    except OSError as exc:
        raise SpecError(str(p), "", f"cannot read: {exc.strerror or exc}") from None
    try:
        # utf-8-sig: some editors start a UTF-8 file with a byte-order mark
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise SpecError(str(p), "", "is not UTF-8 text (expected a TOML file)") from None
    return parse_spec(text, source=str(p), name=p.stem)


def parse_spec(text: str, source: str = "<string>", name: str = "spec") -> Spec:
    """Validate spec ``text`` (TOML) and build the model objects.

    Parameters
    ----------
    text : str
        The TOML text.
    source : str
        Where it came from, named in error messages.
    name : str
        Name of the spec (a file's stem).

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        Naming ``source``, the section and the field.

    Examples
    --------
    >>> spec = parse_spec("[device]\\nJ = 1e-4\\nb = 2.5e-3\\nT = 2e-4\\n")
    >>> spec.device.k_lim
    25.0
    >>> spec.motor is None
    True
    """
    if text.startswith("\ufeff"):  # a byte-order mark is not TOML, but harmless
        text = text[1:]
    try:
        return _parse(text, source, name)
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively
        raise SpecError(source, "", "nested too deeply (arrays or inline tables inside one another "
                        "hundreds of levels deep)") from None


#: Deepest nesting of tables and arrays a spec may have (a real one has at most 4).
MAX_DEPTH = 32


def _depth(data: object) -> int:
    """How deeply tables and arrays nest in ``data`` (iterative: no recursion on hostile input)."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, dict):
            children = node.values()
        elif isinstance(node, list):
            children = node
        else:
            continue
        deepest = max(deepest, level)
        if deepest > MAX_DEPTH:
            return deepest
        stack.extend((c, level + 1) for c in children)
    return deepest


def _parse(text: str, source: str, name: str) -> Spec:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(source, "", f"TOML syntax error: {exc}") from None
    except ValueError as exc:  # tomllib's int() refuses more than sys.get_int_max_str_digits() digits
        what = "an integer with too many digits" if "digits" in str(exc) else str(exc).split(";")[0]
        raise SpecError(source, "", f"unreadable value: {what}") from None
    return spec_from_tables(data, source, name, hashlib.sha256(text.encode("utf-8")).hexdigest())


def spec_from_tables(data: Mapping[str, Any], source: str = "<tables>", name: str = "spec",
                     sha256: str | None = None) -> Spec:
    """Validate parsed TOML tables (a dict as :mod:`tomllib` returns it) and build the model objects.

    The same checks as :func:`parse_spec`, for tables that were edited in memory
    (a sweep changes one field of a spec this way: :mod:`stabkit.spec.paths`).

    Parameters
    ----------
    data : mapping
        The top-level tables and keys of a spec.
    source : str
        Where it came from, named in error messages.
    name : str
        Name of the spec.
    sha256 : str, optional
        Hash of the text the tables came from (default: a hash of the tables' canonical JSON).

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        Naming ``source``, the section and the field.
    """
    if sha256 is None:
        import json

        sha256 = hashlib.sha256(json.dumps(data, sort_keys=True, default=repr).encode("utf-8")).hexdigest()
    if _depth(data) > MAX_DEPTH:  # the same answer whatever the interpreter's recursion limit
        raise SpecError(source, "", f"nested too deeply (arrays or tables more than {MAX_DEPTH} levels inside "
                        "one another; a spec needs at most 4)")
    for key, value in data.items():
        if key == "axis":
            if value not in AXES:
                raise SpecError(source, "", f"'axis' must be one of {', '.join(repr(a) for a in AXES)}, "
                                            f"got {describe_value(value)}")
        elif key in TOP_LEVEL_STRINGS:
            if not isinstance(value, str):
                raise SpecError(source, "", f"'{key}' must be a string, got {type(value).__name__}")
        elif key not in SECTIONS:
            expected = ", ".join(TOP_LEVEL_STRINGS + ("axis",) + SECTIONS)
            raise SpecError(source, "", f"unknown key or section '{key}' (expected one of: {expected})")
        elif not isinstance(value, dict):
            raise SpecError(source, "", f"'{key}' must be a table [{key}], got a {type(value).__name__}")
    if "device" not in data:
        raise SpecError(source, "device", "missing section: every spec needs [device] with J, b, T")
    models = {sec: _build_model(source, sec, data[sec]) for sec in HARDWARE_FIELDS if sec in data}
    tables = {sec: _collection(source, sec, data.get(sec, {})) for sec in COLLECTIONS}
    operators = {n: build_operator(source, n, t) for n, t in tables["operators"].items()}
    environments = {n: build_environment(source, n, t) for n, t in tables["environments"].items()}
    controllers = {n: build_controller(source, n, t) for n, t in tables["controllers"].items()}
    scenarios = build_scenarios(source, tables["scenarios"], operators, environments, controllers, models["device"].T)
    report_sweep = (parse_report(source, data[REPORT_SECTION], scenarios, models["device"].T)
                    if REPORT_SECTION in data else None)
    return Spec(
        name=name,
        source=source,
        sha256=sha256,
        title=data.get("title", name),
        description=data.get("description", "").strip(),
        **models,
        operators=operators,
        environments=environments,
        controllers=controllers,
        scenarios=scenarios,
        axis=data.get("axis", "rotary"),
        report_sweep=report_sweep,
        tables=data,
    )


def _build_model(source: str, section: str, table: dict[str, Any]) -> Any:
    fields = HARDWARE_FIELDS[section]
    for key in table:
        if key not in fields:
            raise SpecError(source, section, f"unknown field '{key}' (expected one of: {', '.join(fields)})")
    for key in REQUIRED_FIELDS[section]:
        if key not in table:
            raise SpecError(source, section, f"missing field '{key}'")
    for key, value in table.items():
        if isinstance(value, (dict, list)) or isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SpecError(source, section, f"{key}: expected a number, got {describe_value(value)}")
    kwargs = {fields[k]: v for k, v in table.items()}
    try:
        return _MODEL_CLASSES[section](**kwargs)
    except InputError as exc:
        field = {v: k for k, v in fields.items()}.get(exc.field, exc.field)
        raise SpecError(source, section, f"{field}: {exc.message}") from None


def _collection(source: str, section: str, table: dict[str, Any]) -> dict[str, dict[str, Any]]:
    for item, body in table.items():
        if not isinstance(body, dict):
            raise SpecError(source, section, f"'{item}' must be a table [{section}.{item}], got {describe_value(body)}")
    return dict(table)
