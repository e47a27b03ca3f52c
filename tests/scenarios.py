"""Random scenarios for the reliability suites (not a test module).

* :func:`to_toml` — a small TOML writer (the standard library only reads TOML), so that
  every generated or mutated formulation is a real file that goes through
  :func:`mpctrack.load_formulation` and the CLI like a user's would.
* :func:`planner_table` — options for any registered planner, built from its options
  dataclass alone: defaults, required ``Literal`` fields drawn from their choices and
  required ``str`` fields (team planners' member variants) drawn from the single-UAV
  planners. A planner added later is covered without editing the tests.
* :func:`random_scenario` — a random world (circle and polygon NFZs, occluders, an
  optional road network), UAV starts, a target behaviour from the registry and a planner,
  as a formulation table. The NFZs are placed so that the world *leaves room to turn*
  (:func:`room_to_turn`), the precondition of the no-fly-zone invariant.
* :class:`Ledger` — per-planner counts of scenarios tried, accepted and rejected with the
  factory's reason, printed at the end of a module so that nothing is skipped silently.

Randomness comes from a ``numpy.random.Generator`` the caller seeds (a hypothesis-drawn
integer), so every failing scenario is reproducible from its seed and parameters.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import re
import signal
import typing
from collections import Counter, defaultdict
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, nullcontext
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

import numpy as np

from mpctrack.dynamics.models import DubinsAircraft
from mpctrack.problem import registry
from mpctrack.problem.config import FormulationError

G = 9.81

# ------------------------------------------------------------------------ TOML writer
_BARE = re.compile(r"^[A-Za-z0-9_-]+$")
_ESC = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
        "\r": "\\r"}


def toml_string(s: str) -> str:
    """A TOML basic string (every control character escaped)."""
    out = []
    for ch in s:
        if ch in _ESC:
            out.append(_ESC[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_key(k: str) -> str:
    return k if _BARE.match(k) else toml_string(k)


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        r = repr(v)
        return r if any(c in r for c in ".en") else r + ".0"
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, datetime.date | datetime.time):
        return v.isoformat()
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML for {type(v).__name__}")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, Mapping) for x in v)


def to_toml(data: Mapping[str, Any], _prefix: str = "") -> str:
    """TOML text for a table of scalars, arrays, tables and arrays of tables."""
    lines: list[str] = []
    tables: list[tuple[str, Any]] = []
    for k, v in data.items():
        if isinstance(v, Mapping) or _is_table_array(v):
            tables.append((k, v))
        else:
            lines.append(f"{toml_key(k)} = {toml_value(v)}")
    for k, v in tables:
        path = f"{_prefix}.{toml_key(k)}" if _prefix else toml_key(k)
        if isinstance(v, Mapping):
            lines.append(f"\n[{path}]")
            lines.append(to_toml(v, path))
        else:
            for item in v:
                lines.append(f"\n[[{path}]]")
                lines.append(to_toml(item, path))
    return "\n".join(x for x in lines if x != "") + ("\n" if not _prefix else "")


def write_formulation(directory: Path, data: Mapping[str, Any], stem: str = "f") -> Path:
    p = Path(directory) / f"{stem}.toml"
    p.write_text(to_toml(data), encoding="utf-8")
    return p


# -------------------------------------------------------------------- planner options
def single_uav_planners() -> list[str]:
    return [n for n, e in registry.planners().items() if not e.multi_uav]


def _required_fields(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.init and f.default is dataclasses.MISSING
            and f.default_factory is dataclasses.MISSING]


def planner_table(kind: str, rng: np.random.Generator, members: list[str] | None = None
                  ) -> dict[str, Any]:
    """A ``[planners.<variant>]`` table for ``kind``: its defaults, with every required
    field filled from its type (Literal → a choice; str → a single-UAV planner variant,
    as team planners name their members)."""
    entry = registry.planners()[kind]
    hints = typing.get_type_hints(entry.options)
    table: dict[str, Any] = {"kind": kind}
    members = members if members is not None else single_uav_planners()
    for f in _required_fields(entry.options):
        tp = hints[f.name]
        key = f.metadata.get("key", f"{f.name}_deg" if f.metadata.get("angle") else f.name)
        if get_origin(tp) is Literal:
            table[key] = get_args(tp)[int(rng.integers(len(get_args(tp))))]
        elif tp is str:
            table[key] = members[int(rng.integers(len(members)))]
        elif tp in (int, float):
            lo = f.metadata.get("ge", f.metadata.get("gt", 0))
            table[key] = tp(lo + 1)
        elif tp is bool:
            table[key] = bool(rng.random() < 0.5)
    return table


# ----------------------------------------------------------------------- geometry
def star_polygon(rng: np.random.Generator, center: np.ndarray, radius: float) -> list[list[float]]:
    """A random simple star-shaped polygon (maybe concave) within ``radius`` of centre."""
    n = int(rng.integers(3, 8))
    ang = np.sort(rng.uniform(0, 2 * math.pi, n))
    ang += np.linspace(0, 2 * math.pi, n, endpoint=False) - ang  # spread: no sliver
    ang += rng.uniform(-0.3, 0.3, n) * (2 * math.pi / n)
    r = radius * rng.uniform(0.45, 1.0, n)
    pts = center + np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    return [[round(float(x), 3), round(float(y), 3)] for x, y in pts]


def _zone_distance(a: dict, b: dict) -> float:
    """Lower bound on the gap between two zones, through their bounding circles."""
    return float(np.hypot(*(np.array(a["_c"]) - b["_c"]))) - a["_r"] - b["_r"]


def escape_paths(state: np.ndarray, ac: DubinsAircraft, dt: float = 0.05) -> np.ndarray:
    """Points (2, m, 2) of the left and right full-bank escape loops from ``state``,
    bank-rate transient included, for a full turn plus the roll time."""
    t_roll = 0.0 if ac.bank_rate_max is None else 2 * ac.bank_max / ac.bank_rate_max
    n = int(math.ceil((2 * math.pi / ac.omega_max + t_roll) / dt)) + 1
    out = np.empty((2, n, 2))
    for i, side in enumerate((-1.0, 1.0)):
        s = np.asarray(state, float).copy()
        for k in range(n):
            out[i, k] = s[:2]
            s = ac.step_array(s, np.array(side * ac.bank_max), dt)
    return out


def room_to_turn(form: Any, slack: float = 5.0) -> tuple[bool, str]:
    """The invariant's precondition on a loaded formulation (independent of the guard).

    For every UAV: (1) it starts farther than R_cr + ``slack`` from every NFZ; (2) both
    full-bank escape loops from its start state (bank-rate transient included) stay at
    least R_cr + ``slack`` clear of every NFZ; and (3) the NFZs are separated pairwise by
    more than 2ρ_min (the largest ρ_min of the team), so that no gap between two zones is
    a corridor narrower than a turn.
    """
    world = form.world
    if not world.has_nfz:
        return True, "no NFZ"
    rcr = world.nfz_margin
    shapes = [(c, r) for c, r in zip(world.nfz_centers, world.nfz_radii, strict=True)]
    import shapely

    geoms = [shapely.Point(c).buffer(r, quad_segs=64) for c, r in shapes] + list(
        world.nfz_polygons)
    rho = 0.0
    for k, u in enumerate(form.uavs):
        ac = DubinsAircraft(u.speed, u.altitude, u.bank_max, u.bank_rate_max, form.sim.g)
        rho = max(rho, ac.rho_min)
        state = np.array([*u.position, u.heading, u.bank])
        c0 = float(world.nfz_clearance(state[:2]))
        if c0 <= rcr + slack:
            return False, f"uav[{k}] starts {c0:.1f} m from a NFZ (R_cr {rcr:g})"
        esc = float(np.min(world.nfz_clearance(escape_paths(state, ac))))
        if esc <= rcr + slack:
            return False, f"uav[{k}] escape loop {esc:.1f} m from a NFZ"
    for i in range(len(geoms)):
        for j in range(i + 1, len(geoms)):
            gap = geoms[i].distance(geoms[j])
            if gap <= 2 * rho:
                return False, f"NFZs {i} and {j} {gap:.1f} m apart (2ρ_min {2 * rho:.1f})"
    return True, "ok"


# ----------------------------------------------------------------------- scenarios
def _uav(rng: np.random.Generator, position: np.ndarray, heading: float) -> dict[str, Any]:
    speed = float(rng.uniform(10.0, 25.0))
    u: dict[str, Any] = {
        "position": [round(float(position[0]), 3), round(float(position[1]), 3)],
        "heading_deg": round(math.degrees(heading), 3),
        "speed": round(speed, 3),
        "altitude": round(float(rng.uniform(50.0, 150.0)), 3),
        "bank_max_deg": round(float(rng.uniform(20.0, 45.0)), 3),
    }
    if rng.random() < 0.3:
        u["bank_rate_max_deg"] = round(float(rng.uniform(15.0, 60.0)), 3)
    kind = ("disk", "fov", "poor-sideways")[int(rng.integers(3))]
    cam: dict[str, Any] = {"kind": kind, "range": round(float(rng.uniform(150.0, 350.0)), 3)}
    if kind == "fov":
        cam["aperture_deg"] = round(float(rng.uniform(40.0, 120.0)), 3)
        cam["pan_deg"] = round(float(rng.uniform(-90.0, 90.0)), 3)
    u["camera"] = cam
    return u


def _aircraft(u: Mapping[str, Any]) -> DubinsAircraft:
    rate = u.get("bank_rate_max_deg")
    return DubinsAircraft(u["speed"], u["altitude"], math.radians(u["bank_max_deg"]),
                          None if rate is None else math.radians(rate))


def _road_grid(rng: np.random.Generator, half: float) -> dict[str, Any]:
    """A small jittered grid road network (3×3 to 4×4 nodes), connected, no dead ends."""
    n = int(rng.integers(3, 5))
    spacing = 2 * half * 0.7 / (n - 1)
    x0 = -half * 0.7
    nodes, index = [], {}
    for i in range(n):
        for j in range(n):
            index[i, j] = len(nodes)
            p = np.array([x0 + i * spacing, x0 + j * spacing]) + rng.uniform(-0.15, 0.15, 2) * \
                spacing
            nodes.append([round(float(p[0]), 3), round(float(p[1]), 3)])
    edges = []
    for i in range(n):
        for j in range(n):
            if i + 1 < n:
                edges.append([index[i, j], index[i + 1, j]])
            if j + 1 < n:
                edges.append([index[i, j], index[i, j + 1]])
    return {"nodes": nodes, "edges": edges}


def target_behaviours(roads: bool) -> list[str]:
    return [n for n, e in registry.targets().items() if roads or not e.requires_roads]


def random_scenario(
    rng: np.random.Generator,
    kind: str,
    *,
    roads: bool = False,
    n_uav: int = 1,
    duration: float = 40.0,
    target: str | None = None,
    n_nfz: int | None = None,
    members: list[str] | None = None,
) -> dict[str, Any]:
    """A formulation table: random world with room to turn, UAVs, target and planner.

    The first NFZ is put across the first UAV's path, so that the invariant is tested
    against an interaction, not an empty sky.
    """
    half = float(rng.uniform(600.0, 1200.0))
    dt = float(rng.choice([0.2, 0.25, 0.5]))
    every = int(rng.integers(1, 3)) if dt < 0.5 else 1
    margin = round(float(rng.uniform(0.0, 30.0)), 3)
    uavs = []
    for k in range(n_uav):
        pos = rng.uniform(-0.3 * half, 0.3 * half, 2) if k else np.zeros(2)
        uavs.append(_uav(rng, pos, float(rng.uniform(-math.pi, math.pi))))
    acs = [_aircraft(u) for u in uavs]
    rho = max(a.rho_min for a in acs)
    starts = [np.array([*u["position"], math.radians(u["heading_deg"]), 0.0]) for u in uavs]
    escapes = [escape_paths(s, a) for s, a in zip(starts, acs, strict=True)]

    zones: list[dict[str, Any]] = []
    want = int(rng.integers(1, 6)) if n_nfz is None else n_nfz
    for z in range(want):
        for _attempt in range(200):
            r = float(rng.uniform(20.0, 100.0))
            if z == 0:  # across the first UAV's path
                h = starts[0][2]
                d = float(rng.uniform(2 * rho + r + margin, 2 * rho + r + margin + 300.0))
                lateral = float(rng.uniform(-0.5, 0.5)) * r
                c = starts[0][:2] + d * np.array([math.cos(h), math.sin(h)]) + lateral * \
                    np.array([-math.sin(h), math.cos(h)])
            else:
                c = rng.uniform(-half + r, half - r, 2)
            zone: dict[str, Any] = {"_c": c, "_r": r}
            if rng.random() < 0.4:
                zone.update(kind="polygon", vertices=star_polygon(rng, c, r))
            else:
                zone.update(kind="circle", center=[round(float(c[0]), 3), round(float(c[1]), 3)],
                            radius=round(r, 3))
            # precondition, conservatively through the bounding circle
            clear = min(float(np.min(np.linalg.norm(e - c, axis=-1))) for e in escapes) - r
            if clear <= margin + 10.0:
                continue
            if any(_zone_distance(zone, o) <= 2 * rho + 5.0 for o in zones):
                continue
            zones.append(zone)
            break
    nfz = [{k: v for k, v in z.items() if not k.startswith("_")} for z in zones]

    occluders = []
    for _ in range(int(rng.integers(0, 6))):
        c = rng.uniform(-half * 0.8, half * 0.8, 2)
        h = round(float(rng.uniform(5.0, 60.0)), 3)
        kind_o = ("cylinder", "dome", "prism")[int(rng.integers(3))]
        r = float(rng.uniform(8.0, 40.0))
        if kind_o == "prism":
            occluders.append({"kind": "prism", "vertices": star_polygon(rng, c, r), "height": h})
        else:
            occluders.append({"kind": kind_o, "center": [round(float(c[0]), 3),
                                                         round(float(c[1]), 3)],
                              "radius": round(r, 3), "height": h})

    world: dict[str, Any] = {"bounds": [-half, -half, half, half], "nfz_margin": margin}
    if nfz:
        world["nfz"] = nfz
    if occluders:
        world["occluders"] = occluders
    if roads:
        world["roads"] = _road_grid(rng, half)

    behaviours = target_behaviours(roads)
    behaviour = target or behaviours[int(rng.integers(len(behaviours)))]
    v_uav = min(u["speed"] for u in uavs)
    # the target under the first NFZ, beyond it, or near the first UAV: the first two
    # tempt a tracking planner across the zone
    mode = rng.random()
    if zones and mode < 0.4:
        tpos = zones[0]["_c"] + rng.uniform(-0.5, 0.5, 2) * zones[0]["_r"]
    elif zones and mode < 0.7:
        far = zones[0]["_c"] - starts[0][:2]
        tpos = starts[0][:2] + far * (1.0 + (zones[0]["_r"] + rng.uniform(20, 150)) /
                                      max(float(np.hypot(*far)), 1.0))
    else:
        tpos = starts[0][:2] + rng.uniform(-250.0, 250.0, 2)
    tgt: dict[str, Any] = {
        "behaviour": behaviour,
        "position": [round(float(np.clip(tpos[0], -half, half)), 3),
                     round(float(np.clip(tpos[1], -half, half)), 3)],
        "heading_deg": round(float(rng.uniform(-180.0, 180.0)), 3),
        "speed": round(float(rng.uniform(0.0, 0.9)) * v_uav, 3),
    }
    variant = "p"
    data: dict[str, Any] = {
        "name": "scenario",
        "thesis": "test scenario (tests/scenarios.py)",
        "planner": variant,
        "sim": {"dt": dt, "duration": float(duration), "decide_every": every},
        "world": world,
        "uav": uavs,
        "target": tgt,
        "planners": {variant: planner_table(kind, rng, members)},
    }
    return data


def scenario_flavours(kind: str) -> list[dict[str, Any]]:
    """World flavours a planner may need: with/without roads; two UAVs for a team."""
    multi = registry.planners()[kind].multi_uav
    n = [2] if multi else [1, 2]
    return [{"roads": r, "n_uav": k} for r in (False, True) for k in n]


def planner_error(err: FormulationError) -> bool:
    """Whether a FormulationError is the planner refusing the scenario (its factory or
    its options), as opposed to a bad generated world."""
    return err.field.startswith("planners.") or err.field == "planner"


# ------------------------------------------------------------------------- ledger
class Ledger:
    """Per-planner counts: scenarios tried, accepted, and rejected with reasons."""

    def __init__(self, title: str) -> None:
        self.title = title
        self.tried: Counter[str] = Counter()
        self.accepted: Counter[str] = Counter()
        self.rejected: dict[str, Counter[str]] = defaultdict(Counter)
        self.notes: dict[str, list[str]] = defaultdict(list)
        self.close: Counter[str] = Counter()  # runs that came close (suite-defined)

    def reject(self, kind: str, reason: str) -> None:
        """Count a refusal; numbers are masked so that like reasons group together."""
        self.rejected[kind][re.sub(r"-?\d+(\.\d+)?", "#", reason)[:90]] += 1

    def lines(self) -> list[str]:
        out = [f"{self.title}: planner, scenarios tried / accepted / rejected (reasons)"]
        for kind in sorted(set(self.tried) | set(self.rejected)):
            rej = self.rejected.get(kind, Counter())
            why = "; ".join(f"{n}× {r}" for r, n in rej.most_common(3))
            note = ("  " + "; ".join(self.notes[kind])) if self.notes.get(kind) else ""
            close = f"  [{self.close[kind]} close]" if kind in self.close else ""
            out.append(f"  {kind:<22} {self.tried[kind]:>4} / {self.accepted[kind]:>4} / "
                       f"{sum(rej.values()):>4}{close}  {why}{note}")
        return out

    def as_json(self) -> str:
        return json.dumps({"tried": self.tried, "accepted": self.accepted,
                           "rejected": {k: dict(v) for k, v in self.rejected.items()}},
                          sort_keys=True)


def report(config: Any, lines: list[str]) -> None:
    """Write lines to the terminal summary (bypassing output capture)."""
    tr = config.pluginmanager.getplugin("terminalreporter")
    if tr is None:  # pragma: no cover - -p no:terminal
        print("\n".join(lines))
        return
    cap = config.pluginmanager.getplugin("capturemanager")
    with cap.global_and_fixture_disabled() if cap is not None else nullcontext():
        tr.write_line("")
        for line in lines:
            tr.write_line(line)


# ------------------------------------------------------------------------ watchdog
@contextmanager
def time_limit(seconds: float, what: str = "operation") -> Iterator[None]:
    """Raise TimeoutError if the block runs longer than ``seconds`` (main thread only)."""

    def handler(signum: int, frame: Any) -> None:
        raise TimeoutError(f"{what} took longer than {seconds:g} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def head_on(kind: str, n_uav: int = 1, roads: bool = False, duration: float = 40.0
            ) -> dict[str, Any]:
    """The canonical trap: the target waits under a circular NFZ straight ahead of the
    UAV (a tracking planner wants to overfly it), a polygon NFZ beside; R_cr = 10 m."""
    rng = np.random.default_rng(0)
    uavs = [{"position": [0.0, 0.0], "heading_deg": 0.0, "speed": 15.0, "altitude": 100.0,
             "bank_max_deg": 30.0, "camera": {"kind": "disk", "range": 250.0}},
            {"position": [0.0, -300.0], "heading_deg": 90.0, "speed": 14.0, "altitude": 120.0,
             "bank_max_deg": 35.0, "camera": {"kind": "disk", "range": 250.0}}][:n_uav]
    world: dict[str, Any] = {
        "bounds": [-800.0, -800.0, 800.0, 800.0], "nfz_margin": 10.0,
        "nfz": [{"kind": "circle", "center": [220.0, 0.0], "radius": 60.0},
                {"kind": "polygon", "vertices": [[-300.0, 150.0], [-150.0, 170.0],
                                                 [-200.0, 320.0], [-330.0, 260.0]]}],
    }
    target: dict[str, Any] = {"behaviour": "static", "position": [220.0, 0.0]}
    if roads:
        world["roads"] = {"nodes": [[-500.0, 0.0], [220.0, 0.0], [600.0, 0.0], [220.0, 500.0],
                                    [-500.0, 500.0], [600.0, 500.0]],
                          "edges": [[0, 1], [1, 2], [1, 3], [3, 4], [3, 5], [0, 4], [2, 5]]}
        target = {"behaviour": "road-random", "position": [220.0, 0.0], "speed": 5.0}
    return {
        "name": "head-on", "thesis": "test scenario (tests/scenarios.py)", "planner": "p",
        "sim": {"dt": 0.25, "duration": duration, "decide_every": 2},
        "world": world, "uav": uavs, "target": target,
        "planners": {"p": planner_table(kind, rng, ["target-aim"] if "target-aim" in
                                        single_uav_planners() else None)},
    }


@contextmanager
def memory_limit(extra_bytes: int) -> Iterator[None]:
    """Cap this process's address space at its current size plus ``extra_bytes`` for the
    block (a runaway allocation then raises MemoryError instead of swamping the machine)."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as fh:
        size = int(fh.read().split()[0]) * resource.getpagesize()
    cap = size + extra_bytes
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def accepts(form: Any, steps: int = 3) -> str | None:
    """None if the planner of ``form`` accepts it, else the reason it refuses: its factory
    (FormulationError on planners.*) or, a planner bug, a ConfigValueError raised by its
    first decisions (see OPTIONS_CHECKED_MID_RUN in test_fuzz_formulations.py)."""
    from mpctrack.problem.config import ConfigValueError
    from mpctrack.sim.loop import simulate

    try:
        simulate(form, duration=form.sim.dt * form.sim.decide_every * steps)
    except FormulationError as err:
        if not planner_error(err):
            raise
        return f"factory: {err.field}: {err.reason}"
    except ConfigValueError as err:
        return f"mid-run ConfigValueError: {err}"
    return None


# ------------------------------------------------------------------- long missions
def long_world(kind: str, duration: float, dt: float = 0.5, decide_every: int = 2
               ) -> dict[str, Any]:
    """A long-mission formulation: a target circling 600 m around the arena centre, one
    UAV (two for team planners), an open field (the missions measure endurance and
    memory; NFZs and occlusion are tested elsewhere, and each would add a third to the
    cost of a tick)."""
    uavs = [{"position": [0.0, -400.0], "speed": 15.0, "altitude": 100.0, "bank_max_deg": 30.0,
             "camera": {"kind": "disk", "range": 250.0}},
            {"position": [0.0, 400.0], "speed": 14.0, "altitude": 110.0, "bank_max_deg": 30.0,
             "camera": {"kind": "disk", "range": 250.0}}]
    n = 2 if registry.planners()[kind].multi_uav else 1
    return {
        "name": "long", "thesis": "test scenario (tests/scenarios.py)", "planner": "p",
        "sim": {"dt": dt, "duration": duration, "decide_every": decide_every},
        "world": {"bounds": [-3000.0, -3000.0, 3000.0, 3000.0]},
        "uav": uavs[:n],
        "target": {"behaviour": "circle", "position": [0.0, -600.0], "speed": 4.0,
                   "options": {"radius": 600.0}},
        "planners": {"p": planner_table(kind, np.random.default_rng(0), ["target-aim"] if
                                        "target-aim" in single_uav_planners() else None)},
    }


def _rss() -> int:
    """Resident set size after returning freed heap to the OS (bytes)."""
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except OSError:  # pragma: no cover - not glibc
        pass
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * __import__("resource").getpagesize()


class NotFast(Exception):
    """A long mission stopped early: its planner's decisions are not fast."""


def long_mission(kind: str, duration: float, directory: str, samples: int = 24,
                 fast_ms: float | None = None, check_frac: float = 0.02) -> dict[str, Any]:
    """Fly ``kind`` for ``duration`` s on :func:`long_world`, sampling the RSS at
    ``samples`` evenly spaced decisions (runs in a worker process). With ``fast_ms``,
    the mission stops after its first ``check_frac`` of decisions if their p95 is not
    below ``fast_ms`` (the result then holds ``not_fast``: that p95).

    The objects alive before the flight (the imported modules, ~10⁵ of them) are moved to
    the garbage collector's permanent generation for its duration (``gc.freeze``), so the
    full collection before each RSS sample scans only what the mission made: 26 of them
    cost ~0.2 s each otherwise, half the wall time of a one-hour mission. Frozen objects
    are never freed, so this can only make the measured growth larger, never hide one."""
    import gc
    import time

    from mpctrack import load_formulation
    from mpctrack.sim import loop as sim

    form = load_formulation(write_formulation(Path(directory), long_world(kind, duration),
                                              f"long-{kind}"))
    n_dec = form.n_steps // form.sim.decide_every + 1
    every = max(1, n_dec // samples)
    check = max(10, int(n_dec * check_frac))
    rss: list[tuple[int, int]] = []
    times: list[float] = []
    make = sim.make_planners

    class Sampler:
        def __init__(self, planner: Any) -> None:
            self.planner, self.k = planner, 0

        def decide(self, obs: Any) -> Any:
            if self.k % every == 0:
                rss.append((self.k, _rss()))
            self.k += 1
            t0 = time.thread_time()  # CPU time: a loaded machine's preemptions do not count
            d = self.planner.decide(obs)
            times.append((time.thread_time() - t0) * 1e3)
            if fast_ms is not None and len(times) == check:
                p95 = float(np.percentile(times[1:], 95))
                if p95 >= fast_ms:
                    raise NotFast(p95)
            return d

    sim.make_planners = lambda *a, **k: [(Sampler(p), i) for p, i in make(*a, **k)]
    gc.collect()
    gc.freeze()
    try:
        before = _rss()
        t0 = time.perf_counter()
        res = sim.simulate(form, seed=0)
        wall = time.perf_counter() - t0
    except NotFast as slow:
        return {"kind": kind, "not_fast": slow.args[0], "checked": check}
    finally:
        sim.make_planners = make
        gc.unfreeze()
    log = res.log
    log_bytes = sum(getattr(log, f).nbytes for f in vars(log))
    return {"kind": kind, "steps": len(log.t), "n_steps": form.n_steps, "wall_s": wall,
            "rss_before": before, "rss": rss, "rss_after": _rss(), "log_bytes": log_bytes,
            "metrics": {k: res.metrics[k] for k in ("duration_s", "nfz_incursions",
                                                   "n_decisions", "visibility_ratio",
                                                   "decision_ms_p95", "min_nfz_clearance_m")},
            "t_last": float(log.t[-1]), "p95_first": float(np.percentile(times[1:check], 95))}


BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def load_benchmark(name: str) -> Any:
    """The script ``benchmarks/<name>.py`` as a module (loaded once per process)."""
    import importlib.util
    import sys

    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def assert_same_runs(a: Any, b: Any) -> None:
    """Two runs of one formulation, planner and seed: the same log, field by field, and the
    same metrics, timings aside (a cache switched on or off must change no number)."""
    import dataclasses

    for f in dataclasses.fields(a.log):
        if f.name != "decision_ms":
            np.testing.assert_array_equal(getattr(a.log, f.name), getattr(b.log, f.name),
                                          f.name)
    timing = {k for k in a.metrics if "ms" in k or k in ("wall_s", "realtime_factor")}
    assert {k: v for k, v in a.metrics.items() if k not in timing} == \
        {k: v for k, v in b.metrics.items() if k not in timing}
