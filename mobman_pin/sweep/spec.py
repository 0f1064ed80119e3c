"""A sweep file: its schema, its validation and the runs it describes
(:class:`Sweep`, :func:`load_sweep`, :func:`sweep_from_dict`).

A sweep file (TOML) names a base scenario and, for any scenario key, a
distribution (``uniform``, ``normal``, ``loguniform``, ``choice``) or a grid,
the number of samples, the variants to compare on the same samples and a
seed::

    name = "my_sweep"
    scenario = "paper_impact"            # a shipped name, or a path relative to this file
    samples = 100
    seed = 1
    [set]                                # fixed overrides of the base scenario
    duration = 20.0
    [parameters]                         # one distribution per key
    "uncertainty.payload" = { uniform = [0.0, 1.0] }
    "uncertainty.base_mass_scale" = { normal = [1.0, 0.1] }
    [variants]                           # overrides per variant
    PD = { "observer.form" = "off" }
    PD-DOB = {}

(or ``[grid]`` with a list of values per key instead of ``samples`` and
``[parameters]``). Run r = s * V + v is sample s of variant v; sample s's
numbers come from ``numpy.random.SeedSequence(seed).spawn(samples)[s]``, so
the sampled parameters do not depend on the number of workers or the order
in which runs finish. A scenario with sensors gets its noise seed from the
same sequence.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..common import locations
from ..common.budget import check_memory
from ..common.confinement import confine
from ..common.validation import file_name, suggest
from ..exceptions import ScenarioError
from ..scenario.files import (
    RECORDS,
    confine_urdf,
    first_same,
    load_scenario,
    override_key,
    read_toml,
    same_runs_tail,
    scenario_digest,
    scenario_from_table,
    scenario_path,
    scenario_table,
    urdf_digest,
    with_overrides,
    with_values,
)
from ..scenario.records import RobotSpec, Scenario
from ..sim.disturbances import DISTURBANCES

SWEEP_DIR = locations.SWEEP_DIR
DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
SWEEP_KEYS = (
    "name",
    "description",
    "scenario",
    "samples",
    "seed",
    "set",
    "parameters",
    "grid",
    "variants",
    "tolerance",
)

#: Digits of a run's index in its name, at least: run 42 of NAME is NAME_00042.
RUN_DIGITS: int = 5

#: Memory of one row as the report holds it [bytes], and of each parameter
#: column more (measured on read_rows of 10,000 rows, tracemalloc plus
#: pyarrow's pool: 1.6 kB per row and 70 B per parameter; rounded up).
ROW_BYTES: int = 2048
PARAMETER_BYTES: int = 128

#: Scenario keys whose value is a table of keys: a sweep file that sets one
#: of them to a table wrote a dotted key unquoted (TOML reads
#: ``uncertainty.payload = 1`` as ``{"uncertainty": {"payload": 1}}``).
SECTIONS = (*RECORDS, "reference", "arm_reference", "disturbance", *(f"disturbance.{k}" for k in DISTURBANCES))


# ----------------------------------------------------------------- the file
@dataclass(frozen=True)
class Distribution:
    """How one scenario key is sampled.

    Attributes:
        key: The dotted scenario key (``uncertainty.payload``).
        kind: "uniform" [low, high], "normal" [mean, std], "loguniform"
            [low, high] (both > 0) or "choice" [values...].
        parameters: The numbers (or values, for choice) in brackets above.
    """

    key: str
    kind: str
    parameters: tuple

    def __post_init__(self):
        where = f"parameters.{self.key!r}"
        params = self.parameters
        object.__setattr__(self, "parameters", tuple(params) if isinstance(params, (list, tuple)) else (params,))
        if self.kind not in DISTRIBUTIONS:
            raise ScenarioError(
                f"{where}: unknown distribution {self.kind!r}{suggest(self.kind, DISTRIBUTIONS)}; "
                f"allowed: {', '.join(DISTRIBUTIONS)}"
            )
        p = self.parameters
        if self.kind == "choice":
            if not p:
                raise ScenarioError(f"{where}: choice needs at least one value, got {list(p)}")
            return
        if len(p) != 2 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in p
        ):
            raise ScenarioError(f"{where}: {self.kind} takes two finite numbers, got {list(p)}")
        a, b = p
        if self.kind in ("uniform", "loguniform") and not a < b:
            raise ScenarioError(f"{where}: {self.kind} = {list(p)}: needs low < high")
        if self.kind == "loguniform" and not a > 0:
            raise ScenarioError(f"{where}: loguniform = {list(p)}: needs low > 0")
        if self.kind == "normal" and not b > 0:
            raise ScenarioError(f"{where}: normal = {list(p)}: needs a standard deviation > 0")

    def sample(self, rng: np.random.Generator):
        a = self.parameters
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        value = a[int(rng.integers(len(a)))]
        return value.item() if isinstance(value, np.generic) else value

    def extremes(self) -> list:
        """Values that validation tries: the ends of the range, every choice
        (a normal distribution's mean; its draws are tried by
        :func:`sweep_from_dict`)."""
        if self.kind == "choice":
            return list(self.parameters)
        if self.kind == "normal":
            return [self.parameters[0]]
        return list(self.parameters)

    def spec(self) -> str:
        """The distribution as written in a sweep file: ``{ normal = [1.0, 0.5] }``."""
        return f"{{ {self.kind} = {json.dumps(list(self.parameters))} }}"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep (see the module's docstring for the file).

    Built from a sweep file (:func:`sweep_from_dict`) or from a folder's
    sweep.json (:meth:`from_json`), it checks itself: its name and its
    variants' names are file names, the numbers are in range, no variant
    sets a key that the sweep varies, and the rows it will produce fit the
    memory budget.
    """

    name: str
    base: Scenario
    samples: int
    seed: int
    variants: dict = field(default_factory=dict)
    distributions: tuple = ()
    grid: dict = field(default_factory=dict)
    tolerance: float = 0.01
    description: str = ""
    source: str = ""
    urdfs: dict | None = None

    def __post_init__(self):
        _whole("seed", self.seed, 0)
        _whole("samples", self.samples, 0 if self.grid else 1)
        # it names every run, NAME_00042, a file name of at most 100 characters
        file_name("name", self.name, 100 - len(run_name("", max(self.n_runs - 1, 0))))
        check_tolerance(self.tolerance)
        if not self.variants:
            raise ScenarioError("[variants]: expected at least one variant (e.g. PD-DOB = {})")
        varied = "grid" if self.grid else "parameters"
        for variant, table in self.variants.items():
            file_name("variant", variant)  # it names the worst run's files, worst/VARIANT.npz
            for key in _flat(f"variants.{variant}", _table(f"variants.{variant}", table)):
                for swept in self.swept_keys:
                    if key == swept or key.startswith(swept + ".") or swept.startswith(key + "."):
                        raise ScenarioError(
                            f"variants.{variant} sets {key!r}, which the sweep varies ([{varied}] "
                            f"{swept!r}): a key is either swept or set by a variant, not both"
                        )
        named = self.urdfs_named()
        if self.urdfs is None:  # a sweep file: its URDFs as they are now (sweep.json records them)
            object.__setattr__(self, "urdfs", {urdf: urdf_digest(RobotSpec(urdf=urdf)) for urdf in named})
        else:  # read back: the URDFs recorded are the ones its runs load
            check_urdfs(self.urdfs, named)
        check_memory(
            f"the rows of {self.n_runs} runs",
            self.n_runs * (ROW_BYTES + PARAMETER_BYTES * len(self.swept_keys)),
            "use fewer samples (or fewer grid values)",
        )

    def urdfs_named(self) -> list[str]:
        """Every ``robot.urdf`` a run of the sweep may load: the base's, a
        grid's or a choice's values, each variant's."""
        named = [self.base.robot.urdf]
        if self.grid:
            named += self.grid.get(URDF_KEY, [])
        named += [v for d in self.distributions if d.key == URDF_KEY for v in d.parameters]
        named += [table[URDF_KEY] for table in self.variants.values() if URDF_KEY in table]
        return list(dict.fromkeys(v for v in named if isinstance(v, str)))

    def urdf_sha256(self, scenario: Scenario) -> str:
        """The recorded content digest of the URDF a run's scenario loads (:attr:`urdfs`)."""
        assert self.urdfs is not None  # __post_init__ fills it
        return self.urdfs[scenario.robot.urdf]

    @property
    def n_samples(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) if self.grid else self.samples

    @property
    def n_runs(self) -> int:
        return self.n_samples * len(self.variants)

    @property
    def swept_keys(self) -> list[str]:
        return list(self.grid) if self.grid else [d.key for d in self.distributions]

    def sampled(self, sample: int) -> dict:
        """The swept parameters of sample ``sample`` (grid point or draw), and
        the sample's own seed for the scenario's noise."""
        # the child SeedSequence(seed).spawn(n)[sample] is, exactly, this one
        child = np.random.SeedSequence(self.seed, spawn_key=(sample,))
        if self.grid:
            params = self.grid_point(sample)
        else:
            rng = np.random.default_rng(child)
            params = {d.key: d.sample(rng) for d in self.distributions}
        return {"parameters": params, "noise_seed": int(child.generate_state(1)[0])}

    def grid_point(self, sample: int) -> dict:
        """Point ``sample`` of the grid, in the order of
        ``itertools.product(*grid.values())`` (the last key varies fastest),
        decoded from the index digit by digit: the grid is never listed."""
        point = {}
        for key, values in reversed(self.grid.items()):
            sample, digit = divmod(sample, len(values))
            point[key] = values[digit]
        return {key: point[key] for key in self.grid}

    def _description(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "base": scenario_table(self.base),
            "samples": self.samples,
            "seed": self.seed,
            "variants": self.variants,
            "tolerance": self.tolerance,
            "grid": self.grid,
            "parameters": {d.key: {d.kind: list(d.parameters)} for d in self.distributions},
            "runs": self.n_runs,
            "swept": self.swept_keys,
            "urdfs": self.urdfs,
        }

    @property
    def identity(self) -> str:
        """A digest of the resolved sweep (all but where its file was read
        from): two sweeps with one identity run the same runs."""
        text = json.dumps(self._description(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def to_json(self) -> dict:
        """Everything needed to rebuild the sweep's runs (:meth:`from_json`), and its identity."""
        return {**self._description(), "source": self.source, "identity": self.identity}

    @classmethod
    def from_json(cls, info: dict) -> "Sweep":
        """The sweep written by :meth:`to_json` (e.g. into a sweep folder's
        sweep.json), checked as a sweep file is. Its base's URDF is a path
        the file names: confine it before loading the robot
        (:func:`mobman_pin.scenario.files.stored_scenario`, as the report does).

        Raises:
            MobmanError: A key missing, or a value that does not validate.
        """
        for key in ("name", "base", "samples", "seed", "variants", "tolerance", "grid", "parameters"):
            if key not in info:
                raise ScenarioError(f"no key {key!r}")
        if "urdfs" not in info:
            raise ScenarioError(
                "no key 'urdfs' (the content of the URDFs its runs load, recorded since 0.3): "
                "run the sweep again into a new folder"
            )
        return cls(
            name=info["name"],
            base=scenario_from_table(info["base"], "base"),
            samples=info["samples"],
            seed=info["seed"],
            variants=_table("variants", info["variants"]),
            tolerance=info["tolerance"],
            grid=_grid(info["grid"]),
            distributions=_distributions(info["parameters"]),
            description=str(info.get("description", "")),
            source=str(info.get("source", "")),
            urdfs=info["urdfs"],
        )

    def scenario(self, run_index: int) -> tuple[Scenario, dict]:
        """The resolved scenario of a run and its description (sample,
        variant, and the swept keys' values as the resolved scenario holds
        them: an angle written "pi/8" as its number, a number the scenario
        applies to every joint as that number)."""
        scenario, _, run = self.resolved(run_index)
        return scenario, run

    def resolved(self, run_index: int) -> tuple[Scenario, dict, dict]:
        """:meth:`scenario` with the scenario's table (:func:`~mobman_pin.scenario.files.scenario_table`)
        that the description was read from: (scenario, table, description)."""
        names = list(self.variants)
        sample, variant = divmod(run_index, len(names))
        drawn = self.sampled(sample)
        values = {**drawn["parameters"], **self.variants[names[variant]], "name": run_name(self.name, run_index)}
        if self.base.sensors.enabled:
            values["sensors.seed"] = drawn["noise_seed"]
        scenario = with_values(self.base, values)
        table = scenario_table(scenario)
        used = {key: _resolved(table, key, value) for key, value in drawn["parameters"].items()}
        return (
            scenario,
            table,
            {
                "run": run_index,
                "sample": sample,
                "variant": names[variant],
                "parameters": used,
                "noise_seed": drawn["noise_seed"],
            },
        )

    def planned(self, run_index: int) -> tuple[dict, dict]:
        """A run as the sweep plans it: its resolved scenario's table and its
        description (:meth:`resolved`) with the content digest of the URDF
        it loads as the sweep recorded it (``urdf_sha256``) and the
        scenario's digest over both (``digest``): what its row records."""
        scenario, table, run = self.resolved(run_index)
        run["urdf_sha256"] = self.urdf_sha256(scenario)
        run["digest"] = scenario_digest(scenario, run["urdf_sha256"])
        return table, run

    def drawn_range(self, key: str) -> tuple[tuple[int, float], tuple[int, float]]:
        """(sample, value) of the smallest and of the largest draw of ``key``
        over the sweep's samples (each sample drawn in turn, none kept)."""
        low: tuple[int, float] | None = None
        high: tuple[int, float] | None = None
        for sample in range(self.n_samples):
            value = self.sampled(sample)["parameters"][key]
            if low is None or value < low[1]:
                low = (sample, value)
            if high is None or value > high[1]:
                high = (sample, value)
        assert low is not None and high is not None  # a sweep has at least one sample
        return low, high


def row_value(value):
    """A swept parameter as a row holds it: a list as its JSON text, any other value as it is."""
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return value


def run_name(sweep_name: str, run_index: int) -> str:
    """The scenario name of a run: the sweep's name, "_" and the index in at
    least :data:`RUN_DIGITS` digits."""
    return f"{sweep_name}_{run_index:0{RUN_DIGITS}d}"


def _resolved(table: dict, key: str, drawn):
    """The value of dotted ``key`` in a resolved scenario table; for a drawn
    number that the scenario holds once per joint, that number."""
    value = table
    for part in key.split("."):
        value = value[part]
    if isinstance(value, list) and not isinstance(drawn, list) and value and all(v == value[0] for v in value):
        return value[0]
    return value


def check_urdfs(urdfs, named: list[str]) -> dict:
    """``urdfs`` if it records a content digest (SHA-256, hexadecimal, or ""
    for a file that could not be read) for each URDF in ``named``, and no
    other.

    Raises:
        ScenarioError: Not a table of those, naming the first entry that is not.
    """
    if not isinstance(urdfs, dict):
        raise ScenarioError(f"urdfs = {urdfs!r:.80}: expected a table of URDF to its content's SHA-256")
    for urdf, digest in urdfs.items():
        if not (isinstance(digest, str) and (digest == "" or (len(digest) == 64 and _is_hex(digest)))):
            raise ScenarioError(f"urdfs.{urdf!r:.80} = {digest!r:.80}: expected a SHA-256 in hexadecimal")
    if set(urdfs) != set(named):
        raise ScenarioError(f"urdfs records {sorted(urdfs)!r:.160}, but the sweep's runs load {sorted(named)!r:.160}")
    return urdfs


def _is_hex(text: str) -> bool:
    return all(c in "0123456789abcdef" for c in text)


def check_tolerance(value) -> float:
    """``value`` if it is a tolerance on the max tracking error: a finite number > 0 [m].

    Raises:
        ScenarioError: Not one.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ScenarioError(f"tolerance = {value!r}: expected a positive number of metres")
    return value


def _whole(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ScenarioError(f"{name} = {value!r}: expected a whole number >= {low}")
    return value


def load_sweep(path: str | Path, overrides: list[str] | None = None) -> Sweep:
    """Read and validate a sweep file whole before anything runs.

    ``overrides`` (``key=value``) apply to the base scenario, as ``--set``.

    Raises:
        ScenarioError: The first problem, naming the key and the value.
    """
    path = Path(path)
    return sweep_from_dict(read_toml(path, "sweep file"), path, overrides, from_file=True)


def sweep_from_dict(
    raw: dict, path: Path = Path("sweep.toml"), overrides: list[str] | None = None, *, from_file: bool = False
) -> Sweep:
    """Validate a sweep table (as read from TOML); see :func:`load_sweep`.

    The base scenario is its file, then the sweep's ``[set]``, then
    ``overrides`` (``--set``: the user's word is last). A key set by
    ``[set]`` and swept is swept: every run sets its swept keys over the
    base. A ``--set`` on a swept key or on a key a variant sets would be
    ignored in those runs and is refused (:func:`_refuse_ignored`).

    Args:
        path: The file the table comes from: a base scenario given as a
            relative path is relative to it.
        from_file: The table was read from ``path`` (which may come from
            someone else): a base scenario given as a path must lie within
            its roots (:func:`mobman_pin.common.confinement.confine`). A table built
            in Python is the user's own.
    """
    where = str(path)
    for key in raw:
        if key not in SWEEP_KEYS:
            raise ScenarioError(
                f"{where}: unknown key {key!r}{suggest(key, SWEEP_KEYS)}; allowed: {', '.join(SWEEP_KEYS)}"
            )
    base_name = raw.get("scenario")
    if not isinstance(base_name, str):
        raise ScenarioError(f"scenario = {base_name!r}: expected the name of a shipped scenario or a path")
    base = load_scenario(_base_file(base_name, path, from_file))
    # a robot.urdf the file sets anywhere is a path it names: confined like the base's (a table built in
    # Python is the user's own)
    urdf = (lambda value: confine_urdf(value, path) if isinstance(value, str) else value) if from_file else None
    fixed = _confined(_flat("[set]", _table("set", raw.get("set", {}))), urdf)
    if fixed:
        base = _with(base, fixed, "set")
    if overrides:  # the user's --set last: over the base scenario's file and the sweep's [set]
        base = with_overrides(base, list(overrides))
    has_grid, has_parameters = "grid" in raw, "parameters" in raw
    if has_grid and (has_parameters or "samples" in raw):
        raise ScenarioError(f"{where}: a [grid] and samples/[parameters] at once; a sweep is one or the other")
    grid = _grid(raw["grid"], urdf) if has_grid else {}
    distributions = () if has_grid else _distributions(raw.get("parameters", {}), urdf)
    variants = {
        name: _confined(_table(f"variants.{name}", table), urdf)
        for name, table in _table("variants", raw.get("variants", {"default": {}})).items()
    }
    _refuse_ignored(overrides or [], grid or {d.key: None for d in distributions}, variants, where)
    sweep = Sweep(
        name=raw.get("name", path.stem),
        base=base,
        samples=0 if has_grid else raw.get("samples", 1),
        seed=raw.get("seed", 0),
        variants=variants,
        distributions=distributions,
        grid=grid,
        tolerance=raw.get("tolerance", 0.01),
        description=str(raw.get("description", "")),
        source=str(path),
    )
    # every key and range is tried before anything runs: each variant with
    # each end of every distribution (or every grid value), and with the
    # smallest and largest of a normal distribution's actual draws
    normal = {d.key: d for d in distributions if d.kind == "normal"}
    drawn = {key: sweep.drawn_range(key) for key in normal}
    trials = {variant: _with(base, table, f"variants.{variant}") for variant, table in variants.items()}
    same = first_same(list(trials.values()))
    if same is not None:
        first, second = (list(trials)[i] for i in same)
        raise ScenarioError(
            f"{where}: the variants {first!r} and {second!r} run the same scenario" + same_runs_tail(overrides)
        )
    for trial in trials.values():
        for key, values in grid.items() if grid else ((d.key, d.extremes()) for d in distributions):
            for value in values:
                _with(trial, {key: value}, f"{'grid' if grid else 'parameters'}.{key!r}")
        for key, draws in drawn.items():
            for sample, value in draws:
                _with(
                    trial, {key: value}, f"parameters.{key!r} = {normal[key].spec()}: sample {sample} draws {value!r}"
                )
    sweep.scenario(0)
    return sweep


def _refuse_ignored(overrides: list[str], swept: dict, variants: dict, where: str) -> None:
    """A ``--set`` on a key the sweep sets in every run (a swept key, or a
    key a variant sets) would be ignored: refused, naming the key and who sets it."""
    for item in overrides:
        key = override_key(item)
        if key in swept:
            raise ScenarioError(
                f"--set {item}: {where} sweeps {key!r}, so every run sets it and the --set would be ignored; "
                "change its range in the sweep file instead"
            )
        owners = [name for name, table in variants.items() if key in table]
        if owners:
            raise ScenarioError(
                f"--set {item}: {where}'s variant{'s' if len(owners) > 1 else ''} {', '.join(map(repr, owners))} "
                f"set{'' if len(owners) > 1 else 's'} {key!r} over the base, so the --set would be ignored there"
            )


#: The scenario key whose value is a path: a sweep file that sets it names a file.
URDF_KEY = "robot.urdf"


def _base_file(base_name: str, path: Path, from_file: bool) -> Path:
    """The base scenario's file: a shipped one by name, or a path (relative
    to the sweep file), confined when the sweep was read from a file (any
    path, whatever its suffix)."""
    named = Path(base_name)
    if named.suffix != ".toml" and not named.is_absolute() and not (path.parent / named).exists():
        return scenario_path(base_name)  # a shipped name (a misspelt one is told the nearest)
    if from_file:
        return confine(named, path, f"the scenario {base_name!r}")
    return named if named.is_absolute() else path.parent / named


def _confined(table: dict, urdf) -> dict:
    """``table`` (dotted keys to values) with its robot.urdf passed through
    ``urdf`` (None: as it is)."""
    if urdf is None or URDF_KEY not in table:
        return table
    return {**table, URDF_KEY: urdf(table[URDF_KEY])}


def _grid(table, urdf=None) -> dict:
    """The ``[grid]`` table: a non-empty list of values per key (robot.urdf's through ``urdf``)."""
    grid = {}
    for key, values in _flat("[grid]", _table("grid", table)).items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"grid.{key!r} = {values!r}: expected a non-empty list of values")
        grid[key] = [urdf(v) for v in values] if key == URDF_KEY and urdf is not None else list(values)
    return grid


def _distributions(table, urdf=None) -> tuple[Distribution, ...]:
    """The ``[parameters]`` table: one distribution per key (robot.urdf's choices through ``urdf``)."""
    out = []
    for key, spec in _flat("[parameters]", _table("parameters", table)).items():
        if not isinstance(spec, dict) or len(spec) != 1:
            raise ScenarioError(
                f"parameters.{key!r} = {spec!r}: expected one distribution, e.g. {{ uniform = [0.8, 1.2] }}"
            )
        ((kind, params),) = spec.items()
        if key == URDF_KEY and urdf is not None and isinstance(params, list):
            params = [urdf(v) for v in params]
        out.append(Distribution(key, kind, params))
    return tuple(out)


def _table(name: str, value) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"[{name}] must be a table, got {value!r}")
    return value


def _flat(where: str, table: dict) -> dict:
    """``table`` if no key of it sets a scenario section to a table: that is
    what TOML makes of an unquoted dotted key (``observer.form = "off"``
    reads as ``{"observer": {"form": "off"}}``, which would replace the
    whole section)."""
    for key, value in table.items():
        if isinstance(value, dict) and key in SECTIONS:
            raise ScenarioError(
                f"{where}: {key} = {value!r} reads as a table: TOML splits an unquoted dotted key "
                f'into tables; quote it: "{_dotted(key, value)}" = ...'
            )
    return table


def _dotted(key: str, value) -> str:
    """The first dotted key of nested tables, down to a value or a distribution."""
    while isinstance(value, dict) and value and not (len(value) == 1 and next(iter(value)) in DISTRIBUTIONS):
        inner, value = next(iter(value.items()))
        key = f"{key}.{inner}"
    return key


def _with(scenario: Scenario, table: dict, where: str) -> Scenario:
    try:
        return with_values(scenario, table)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
