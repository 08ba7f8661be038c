"""A problem as a scene: bodies, a deterministic layout and the mounts its goal asks for, then MJCF.

Every object of the problem is a free rigid body on a table whose top is at z = 0. Its shape,
size and mass come from the object's properties in the `.tnet` problem, else from its type::

    wheel: part[4] "plastic wheel" { shape = "cylinder", size = [0.04, 0.012], mass = 0.01 }

`size` is in metres, full extents: a box `[x, y, z]` (one number: a cube), a cylinder
`[diameter, height]`, a sphere its diameter; `mass` is in kilograms.

Each goal atom `attached(p, to)` gives `to` a mount for `p`: the assembled product is laid out
flat, every part standing on the table beside the one it is mounted onto (eight directions, in
goal order, breadth-first from the product's base: the part that others are mounted onto but
that is mounted onto nothing). A mount is the relative pose of `p` in that layout, so welds made
at mounts agree with each other even when the goal's joints form a cycle. Each goal atom
`stored(x, at)` makes `at` a location (a fixed plate) with a slot for `x`; each init atom
`on(x, y)` stacks `x` on `y`. The bases and locations stand in a row in front of the robot; the
loose parts lie in rows behind it, one block per product, then the others. No randomness: the
same problem gives the same scene.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from thinknet_dsl.model import ir

MOUNT_PREDICATES = frozenset({"attached"})
"""Goal predicates whose atoms `(p, to)` are joints made at a mount of `to`."""
PLACE_PREDICATES = frozenset({"at", "stored"})
"""Goal predicates whose atoms `(x, place)` put `x` at a location: `place` is a fixture with a slot for `x`."""
STACK_PREDICATES = frozenset({"on"})
"""Init predicates whose atoms `(x, y)` stack `x` on `y` at the start."""

TABLE = (0.6, 0.45, 0.02)  # half extents of the table top, metres
GAP = 0.004  # between mounted parts, metres
ASSEMBLY_Y = -0.2  # where the products are built and the locations are
ROW_GAP = 0.05  # between the products (and locations) in that row
PARTS_Y = 0.06  # where the rows of loose parts start
PARTS_HALF_WIDTH = 0.4  # how far left and right the rows go
SPACING = 0.025  # between loose parts
BLOCK_GAP = 0.06  # between the blocks of loose parts of different products
SHAPES = ("box", "cylinder", "sphere")
DEFAULTS: dict[str, tuple[str, tuple[float, ...], float]] = {
    "part": ("box", (0.03, 0.03, 0.03), 0.03),
    "tool": ("box", (0.12, 0.02, 0.02), 0.05),
}
FALLBACK = ("box", (0.04, 0.04, 0.04), 0.05)
COLORS: dict[str, tuple[float, float, float]] = {
    "green": (0.2, 0.6, 0.25),
    "white": (0.92, 0.92, 0.9),
    "orange": (0.95, 0.5, 0.1),
    "yellow": (0.95, 0.85, 0.2),
    "blue": (0.2, 0.35, 0.8),
    "red": (0.8, 0.2, 0.2),
    "black": (0.12, 0.12, 0.12),
}
METAL = (0.62, 0.64, 0.68)
PALETTE = ((0.55, 0.4, 0.3), (0.4, 0.55, 0.6), (0.6, 0.5, 0.65), (0.5, 0.6, 0.4), (0.7, 0.6, 0.45))
DIRECTIONS = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1))

Vec = tuple[float, float, float]


class SceneError(Exception):
    """A problem that cannot become a scene; `span` locates the cause in the `.tnet` source."""

    def __init__(self, message: str, span: ir.Span | None = None) -> None:
        super().__init__(f"{span}: {message}" if span else message)
        self.span = span


@dataclass(frozen=True)
class Body:
    """One object of the problem as a rigid body; `half` are its half extents, `pos` where it starts."""

    name: str
    shape: str
    size: tuple[float, ...]
    mass: float
    rgba: tuple[float, float, float, float]
    pos: Vec
    fixed: bool = False
    """A location: part of the table, it never moves."""

    @property
    def half(self) -> Vec:
        return half_extents(self.shape, self.size)

    @property
    def geom_size(self) -> tuple[float, ...]:
        """MuJoCo's `size`: half extents, radius and half height, or radius."""
        if self.shape == "box":
            return self.half
        if self.shape == "cylinder":
            return (self.size[0] / 2, self.size[1] / 2)
        return (self.size[0] / 2,)


@dataclass(frozen=True)
class Mount:
    """Where `part` goes on `onto`: its position in the frame of `onto` (orientations stay aligned)."""

    part: str
    onto: str
    pos: Vec


@dataclass(frozen=True)
class Slot:
    """Where `item` is put at the location `place`: its position in the frame of `place`."""

    item: str
    place: str
    pos: Vec


@dataclass(frozen=True)
class Hand:
    """A robot's gripper: where its base stands, how far it reaches, what it may lift."""

    robot: str
    base: Vec
    reach: float
    payload: float | None


@dataclass(frozen=True)
class Scene:
    """Everything the simulator is built from; `products` are the roots of the assemblies."""

    problem: str
    bodies: dict[str, Body]
    mounts: dict[tuple[str, str], Mount]
    components: tuple[tuple[str, ...], ...]
    products: tuple[str, ...]
    hands: dict[str, Hand]
    slots: dict[tuple[str, str], Slot]

    def component(self, name: str) -> tuple[str, ...]:
        """The objects of the assembly `name` belongs to (just itself when it is in none)."""
        return next((c for c in self.components if name in c), (name,))


def half_extents(shape: str, size: tuple[float, ...]) -> Vec:
    if shape == "box":
        return (size[0] / 2, size[1] / 2, size[2] / 2)
    if shape == "cylinder":
        return (size[0] / 2, size[0] / 2, size[1] / 2)
    return (size[0] / 2,) * 3


def _numbers(value: object) -> tuple[float, ...] | None:
    items = value if isinstance(value, list) else [value]
    if all(isinstance(v, int | float) and not isinstance(v, bool) and v > 0 for v in items):
        return tuple(float(v) for v in items)
    return None


def _size(shape: str, value: object, decl: ir.ObjectDecl) -> tuple[float, ...]:
    wanted = {"box": 3, "cylinder": 2, "sphere": 1}[shape]
    numbers = _numbers(value)
    if numbers is not None and shape == "box" and len(numbers) == 1:
        numbers = numbers * 3
    if numbers is None or len(numbers) != wanted:
        form = {"box": "[x, y, z] (or one number)", "cylinder": "[diameter, height]", "sphere": "a diameter"}[shape]
        raise SceneError(f"object `{decl.name}`: `size` of a {shape} is {form} in metres, all > 0", decl.span)
    return numbers


def _rgba(decl: ir.ObjectDecl, index: int) -> tuple[float, float, float, float]:
    color = decl.properties.get("color")
    if isinstance(color, str) and color in COLORS:
        return (*COLORS[color], 1.0)
    if decl.properties.get("material") == "metal":
        return (*METAL, 1.0)
    return (*PALETTE[index % len(PALETTE)], 1.0)


def body_shape(kb: ir.KnowledgeBase, decl: ir.ObjectDecl) -> tuple[str, tuple[float, ...], float]:
    """The shape, full size and mass of an object: its properties, else the defaults of its type."""
    kind = next((t for t in DEFAULTS if kb.is_subtype(decl.type.name, t)), None)
    shape, size, mass = DEFAULTS[kind] if kind else FALLBACK
    props = decl.properties
    if "shape" in props:
        if props["shape"] not in SHAPES:
            raise SceneError(f"object `{decl.name}`: `shape` is one of {', '.join(SHAPES)}", decl.span)
        shape = str(props["shape"])
        if "size" not in props:
            size = {"box": size, "cylinder": size[:2], "sphere": size[:1]}[shape]
    if "size" in props:
        size = _size(shape, props["size"], decl)
    if "mass" in props:
        numbers = _numbers(props["mass"])
        if numbers is None or len(numbers) != 1:
            raise SceneError(f"object `{decl.name}`: `mass` is a number of kilograms > 0", decl.span)
        mass = numbers[0]
    return shape, size, mass


def pairs(atoms: Sequence[ir.Atom], predicates: frozenset[str], problem: ir.Problem) -> list[tuple[str, str]]:
    """The object pairs of the positive two-argument atoms of `predicates`, in order, each once."""
    names = problem.instances()
    found: list[tuple[str, str]] = []
    for atom in atoms:
        if atom.predicate in predicates and not atom.negated and len(atom.args) == 2:
            pair = (atom.args[0].name, atom.args[1].name)
            if pair[0] == pair[1]:
                raise SceneError(f"`{atom}` relates `{pair[0]}` to itself", atom.span)
            if all(n in names for n in pair) and pair not in found:
                found.append(pair)
    return found


def _slots(places: Sequence[tuple[str, str]], half: dict[str, Vec], problem: ir.Problem) -> dict:
    """A slot for each item the goal puts at a location, side by side along the location's x (else y) axis."""
    slots: dict[tuple[str, str], Slot] = {}
    for place in dict.fromkeys(p for _, p in places):
        items = [i for i, p in places if p == place]
        width = max(2 * half[i][0] for i in items)
        depth = max(2 * half[i][1] for i in items)
        hx, hy, hz = half[place]
        if len(items) * width <= 2 * hx and depth <= 2 * hy:
            axis, pitch = 0, 2 * hx / len(items)
        elif len(items) * depth <= 2 * hy and width <= 2 * hx:
            axis, pitch = 1, 2 * hy / len(items)
        else:
            span = problem.instances()[place].span
            raise SceneError(f"the {len(items)} objects the goal puts at `{place}` do not fit on it", span)
        for k, item in enumerate(items):
            offset = -(hx if axis == 0 else hy) + (k + 0.5) * pitch
            pos = (offset, 0.0) if axis == 0 else (0.0, offset)
            slots[(item, place)] = Slot(item, place, (*pos, hz + half[item][2] + 0.003))
    return slots


def _stacked(stacks: Sequence[tuple[str, str]], start: dict, half: dict[str, Vec]) -> dict[str, Vec]:
    """Start positions of the stacked objects, each centred on the one under it."""
    under = dict(stacks)
    found: dict[str, Vec] = {}

    def place(name: str, seen: tuple[str, ...]) -> Vec:
        if name in found:
            return found[name]
        if name not in under or name in seen:
            x, y = start[name]
            found[name] = (x, y, half[name][2] + 0.0005)
            return found[name]
        below = place(under[name], (*seen, name))
        found[name] = (below[0], below[1], below[2] + half[under[name]][2] + half[name][2] + 0.0005)
        return found[name]

    for name in start:
        place(name, ())
    for name in under:
        place(name, ())
    return found


def _components(names: Sequence[str], joints: Sequence[tuple[str, str]]) -> list[tuple[str, list[str]]]:
    """Each assembly as its root and its members in breadth-first order."""
    neighbours: dict[str, list[str]] = {n: [] for n in names}
    for part, onto in joints:
        neighbours[part].append(onto)
        neighbours[onto].append(part)
    parts = {part for part, _ in joints}
    seen: set[str] = set()
    found = []
    for name in names:
        if name in seen or not neighbours[name]:
            continue
        members = _reach(name, neighbours)
        root = next((m for m in names if m in members and m not in parts), name)
        order = _reach(root, neighbours)
        seen.update(order)
        found.append((root, order))
    return found


def _reach(start: str, neighbours: dict[str, list[str]]) -> list[str]:
    order, queue = [start], [start]
    while queue:
        node = queue.pop(0)
        for other in neighbours[node]:
            if other not in order:
                order.append(other)
                queue.append(other)
    return order


def _layout(root: str, joints: Sequence[tuple[str, str]], half: dict[str, Vec]) -> dict[str, tuple[float, float]]:
    """Positions of an assembly's members relative to its root, each beside the one it was reached from."""
    neighbours: dict[str, list[str]] = {}
    for part, onto in joints:
        neighbours.setdefault(part, []).append(onto)
        neighbours.setdefault(onto, []).append(part)
    pos = {root: (0.0, 0.0)}
    used: dict[str, list[tuple[int, int]]] = {root: []}
    queue = [root]
    while queue:
        node = queue.pop(0)
        for other in neighbours.get(node, []):
            if other in pos:
                continue
            free = [d for d in DIRECTIONS if d not in used[node]]
            ring = 1 + len(used[node]) // len(DIRECTIONS)
            dx, dy = free[0] if free else DIRECTIONS[len(used[node]) % len(DIRECTIONS)]
            sx = (half[node][0] + half[other][0] + GAP) * ring
            sy = (half[node][1] + half[other][1] + GAP) * ring
            pos[other] = (pos[node][0] + dx * sx, pos[node][1] + dy * sy)
            used[node].append((dx, dy))
            used[other] = [(-dx, -dy)]
            queue.append(other)
    return pos


def _grid(blocks: Sequence[Sequence[str]], half: dict[str, Vec]) -> dict[str, tuple[float, float]]:
    """The loose parts in rows behind the robot, block after block (one per product, then the others)."""
    found: dict[str, tuple[float, float]] = {}
    x, y, depth = -PARTS_HALF_WIDTH, PARTS_Y, 0.0
    for block in blocks:
        for name in block:
            width = 2 * half[name][0] + SPACING
            if x + width > PARTS_HALF_WIDTH and depth > 0:
                x, y, depth = -PARTS_HALF_WIDTH, y + depth, 0.0
            found[name] = (x + width / 2, y + half[name][1] + SPACING / 2)
            x += width
            depth = max(depth, 2 * half[name][1] + SPACING)
        x += BLOCK_GAP
    if y + depth > TABLE[1]:
        raise SceneError(f"the {len(found)} loose objects do not fit on the table: make them smaller or fewer")
    return found


def _hands(kb: ir.KnowledgeBase, robots: Sequence[str]) -> dict[str, Hand]:
    hands = {}
    for index, robot in enumerate(robots):
        limits = kb.robots[robot].limits if robot in kb.robots else {}
        x = 0.0 if len(robots) == 1 else -0.35 + 0.7 * index / (len(robots) - 1)
        hands[robot] = Hand(robot, (x, 0.0, 0.0), float(limits.get("reach_m", 0.8)), limits.get("payload_kg"))
    return hands


def build_scene(kb: ir.KnowledgeBase, problem: ir.Problem, robots: Sequence[str]) -> Scene:
    """The scene of `problem`, with a gripper for each of `robots`; raises SceneError on bad properties."""
    instances = problem.instances()
    names = list(instances)
    decl_index = {decl.name: i for i, decl in enumerate(problem.objects)}
    shapes = {name: body_shape(kb, decl) for name, decl in instances.items()}
    half = {name: half_extents(shape, size) for name, (shape, size, _) in shapes.items()}
    joints = pairs(problem.goal, MOUNT_PREDICATES, problem)
    places = pairs(problem.goal, PLACE_PREDICATES, problem)
    locations = list(dict.fromkeys(place for _, place in places))
    stacks = [(x, y) for x, y in pairs(problem.init, STACK_PREDICATES, problem) if x not in locations]
    components = _components(names, joints)
    mounts: dict[tuple[str, str], Mount] = {}
    row: list[dict[str, tuple[float, float]]] = [{name: (0.0, 0.0)} for name in locations]
    for root, members in components:
        layout = _layout(root, [j for j in joints if j[0] in members], half)
        row.append(layout)
        for part, onto in joints:
            if part in members:
                (px, py), (ox, oy) = layout[part], layout[onto]
                mounts[(part, onto)] = Mount(part, onto, (px - ox, py - oy, half[part][2] - half[onto][2]))
    start = _row(row, half)
    on_something = {x for x, _ in stacks}
    blocks = [[n for n in members if n not in start and n not in on_something] for _, members in components]
    taken = {n for block in blocks for n in block}
    blocks.append([n for n in names if n not in start and n not in taken and n not in on_something])
    start.update(_grid([b for b in blocks if b], half))
    positions = _stacked(stacks, start, half)
    bodies = {
        name: Body(
            name,
            shape,
            size,
            mass,
            _rgba(instances[name], decl_index[instances[name].name]),
            positions[name],
            name in locations,
        )
        for name, (shape, size, mass) in shapes.items()
    }
    return Scene(
        problem.name,
        bodies,
        mounts,
        tuple(tuple(members) for _, members in components),
        tuple(root for root, _ in components),
        _hands(kb, robots),
        _slots(places, half, problem),
    )


def _row(layouts: Sequence[dict[str, tuple[float, float]]], half: dict[str, Vec]) -> dict[str, tuple[float, float]]:
    """The locations and the products' bases side by side in front of the robot, each with room for its layout."""
    widths = [
        (min(x - half[n][0] for n, (x, _) in lay.items()), max(x + half[n][0] for n, (x, _) in lay.items()))
        for lay in layouts
    ]
    x = -(sum(hi - lo for lo, hi in widths) + ROW_GAP * max(len(layouts) - 1, 0)) / 2
    found = {}
    for layout, (lo, hi) in zip(layouts, widths, strict=True):
        root = next(iter(layout))
        found[root] = (x - lo, ASSEMBLY_Y)
        x += hi - lo + ROW_GAP
    return found
