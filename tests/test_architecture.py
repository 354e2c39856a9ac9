"""The rooms' one-way arrows (ARCHITECTURE.md), read from the code's own imports (every import statement,
also those inside functions): no cycle between rooms, and the physics twin imports no controller."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "pneutune"


def _room(module: str) -> str:
    """pneutune.rig.core -> rig; pneutune.metrics -> metrics (a top-level module is a room of its own)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "pneutune"


def import_graph() -> dict[str, set[str]]:
    """room -> the rooms its modules import (pneutune.* only; a room's imports of itself left out)."""
    graph: dict[str, set[str]] = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        module = ".".join(rel.parts).removesuffix(".__init__")
        room = _room(module)
        targets = graph.setdefault(room, set())
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
                if node.module == "pneutune":  # from pneutune import names: a module, or an attribute
                    names = [
                        f"pneutune.{a.name}"
                        for a in node.names
                        if (SRC / f"{a.name}.py").exists() or (SRC / a.name).is_dir()
                    ]
            for name in names:
                if name.startswith("pneutune.") and _room(name) != room:
                    targets.add(_room(name))
    return graph


def _cycle(graph):
    """One cycle of rooms as a list, or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m) :] + [m]
            if m not in state and (c := visit(m)):
                return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (c := visit(n)):
            return c
    return None


#: The rooms floor by floor, bottom first (ARCHITECTURE.md): a room imports only rooms on lower floors.
FLOORS = [
    {"pneutune", "_json", "_typing", "devices", "errors", "measurement", "names", "native", "reference"},
    {"operating_point", "validate"},
    {"rig", "control", "ident", "metrics"},
    {"loop", "embedded", "report", "controller_args"},
    {"simulation", "fmu"},
    {"factory"},
    {"runtime"},
    {"experiments"},
    {"sweep"},
    {"cli"},
]


def test_every_room_imports_only_from_the_floors_below():
    floor = {room: i for i, rooms in enumerate(FLOORS) for room in rooms}
    graph = import_graph()
    assert set(graph) <= set(floor), f"place these rooms on a floor: {sorted(set(graph) - set(floor))}"
    wrong = {(a, b) for a, targets in graph.items() for b in targets if floor[b] >= floor[a]}
    assert not wrong, f"imports that do not point down: {sorted(wrong)}"


def test_the_rooms_import_one_way():
    assert _cycle(import_graph()) is None, " -> ".join(_cycle(import_graph()))


@pytest.mark.parametrize(
    "room,forbidden",
    [
        ("rig", {"control", "ident", "simulation", "experiments", "report", "runtime", "cli", "sweep", "factory"}),
        ("control", {"rig", "ident", "simulation", "experiments", "report", "runtime", "cli", "sweep", "factory"}),
        ("ident", {"rig", "control", "simulation", "experiments", "report", "runtime", "cli", "sweep", "factory"}),
        ("metrics", {"rig", "control", "experiments", "report", "runtime", "cli", "sweep"}),
        # the one closed loop stands below the simulation, the factory and the runtime that all use it
        ("loop", {"control", "ident", "simulation", "experiments", "report", "runtime", "cli", "sweep", "factory"}),
    ],
)
def test_peer_rooms_stay_independent(room, forbidden):
    assert not (import_graph()[room] & forbidden), import_graph()[room] & forbidden


def test_the_graph_is_read():
    """The reader sees known arrows (so the tests above cannot pass on an empty graph)."""
    g = import_graph()
    assert {"control", "rig", "ident"} <= g["experiments"] and "control" in g["runtime"]
    assert "loop" in g["simulation"] and "loop" in g["runtime"]


def module_graph() -> dict[str, set[str]]:
    """module -> the pneutune modules it imports (every import statement; ``from pkg import sub`` counts as
    importing ``pkg.sub`` when every name it takes is a submodule)."""
    mods = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        mods[".".join(rel.parts).removesuffix(".__init__")] = path
    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        targets = graph.setdefault(mod, set())
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                subs = [f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in mods]
                names = subs if len(subs) == len(node.names) else [node.module, *subs]
            targets.update(n for n in names if n in mods and n != mod)
    return graph


def test_no_two_modules_import_each_other():
    """Inside a room too, the imports run one way (a circle of files is a knot a reader must hold at once)."""
    g = module_graph()
    assert "pneutune.loop" in g["pneutune.simulation"] and "pneutune.loop.runner" in g["pneutune.runtime.commission"]
    assert _cycle(g) is None, " -> ".join(_cycle(g))
