"""Prompt templates that cannot blow up: jinja2's sandbox with bounds on size and work.

jinja2's sandbox keeps a template away from Python's internals, not from making huge values or
looping for hours: `{{ 'x' * 10**9 }}`, `'x'.ljust(10**9)`, `'%999999999d' % 1`,
`s|indent(10**6)`, loops over `range(100000)` nested three deep. `BoundedEnvironment` renders
with these bounds, each crossing a `TemplateLimit` raised at the template line that crosses it:

- `MAX_PROMPT_CHARS`: the rendered prompt, and every value made on the way (a string's
  characters, a list's or dict's items counted with what they hold; integers at most
  `MAX_INT_DIGITS` digits);
- `MAX_TEMPLATE_MADE`: the characters and items of all the values one rendering makes;
- `MAX_TEMPLATE_STEPS`: the work of one rendering, counted: loop iterations, lookups, calls
  (filters, methods, macros, includes), operators and the items measured;
- `MAX_TEMPLATE_SECONDS`: its time, for work that is not counted (`'y' in s` over a long `s`,
  in a loop).

An operation that can make far more than it is given (`*`, `**`, `%`, `str.format`, padding,
`replace`, `join`, `indent`, `wordwrap`, `expandtabs`, `translate`, `lipsum`) is measured from
its operands before it runs; every other result after. The bounds hold for `render()`, the only
way prompts are rendered.
"""

from __future__ import annotations

import contextvars
import itertools
import math
import re
import string
import time
from collections.abc import Callable, Iterable, Iterator
from copy import copy
from functools import wraps
from typing import Any

import jinja2
from jinja2 import nodes
from jinja2.compiler import CodeGenerator, Frame
from jinja2.runtime import Context, LoopContext, markup_join, str_join
from jinja2.sandbox import SandboxedEnvironment

#: The longest prompt a template may render, and the largest value it may make (characters).
MAX_PROMPT_CHARS = 1_000_000
#: The most characters and items all the values of one rendering may hold together.
MAX_TEMPLATE_MADE = 20 * MAX_PROMPT_CHARS
#: The most steps one rendering may take: a loop iteration costs one per node of the loop's body, an
#: attribute or item lookup one, a call (filter, method, macro, include) or an operator ten,
#: measuring a list or dict one per four items.
MAX_TEMPLATE_STEPS = 1_000_000
#: The longest one rendering may take (seconds).
MAX_TEMPLATE_SECONDS = 10.0
#: The most digits of an integer a template makes (what Python prints by default).
MAX_INT_DIGITS = 4300

CALL_STEPS = 10
MEASURED_PER_STEP = 4
_CLOCK_STEPS = 1000  # how many steps apart the clock is read

_LIMITS = "see docs/prompts.md, Limits"
_SEQUENCES = (str, bytes, list, tuple)
_CONTAINERS = (list, tuple, dict, set, frozenset)
_MADE = (str, bytes, *_CONTAINERS)
_SCALARS = frozenset({int, float, bool, type(None)})
_PERCENT = re.compile(r"%(?:\([^)]*\))?[-#0 +]*(\*|\d+)?(?:\.(\*|\d+))?")
_NUMBER = re.compile(r"\d+")


class TemplateLimit(jinja2.TemplateRuntimeError):
    """A template crossed one of the bounds above; `str()` says which."""


def _digits(value: int) -> int:
    return value.bit_length() * 30103 // 100000 + 1


class Budget:
    """What one rendering has spent: steps, time and the size of the values made."""

    def __init__(self) -> None:
        self.steps = 0
        self.made = 0
        self.deadline = time.monotonic() + MAX_TEMPLATE_SECONDS
        self.next_check = _CLOCK_STEPS
        """When `steps` passes it, the bounds on steps and time are checked."""

    def tick(self, steps: int = 1) -> None:
        self.steps += steps
        if self.steps > self.next_check:
            self._check()

    def _check(self) -> None:
        if self.steps > MAX_TEMPLATE_STEPS:
            raise TemplateLimit(
                f"the template takes more than {MAX_TEMPLATE_STEPS:,} steps (loop iterations, lookups, calls, "
                f"operators): a loop nested too deep? ({_LIMITS})"
            )
        if time.monotonic() > self.deadline:
            raise TemplateLimit(f"the template takes longer than {MAX_TEMPLATE_SECONDS:g} seconds ({_LIMITS})")
        self.next_check = min(self.steps + _CLOCK_STEPS, MAX_TEMPLATE_STEPS)

    def size(self, value: Any) -> int:
        """About how large `value` is as text: a string's length, an integer's digits, a
        container's items plus what they hold (counted until past `MAX_PROMPT_CHARS`)."""
        kind = type(value)
        if kind is str or kind is bytes or kind is range:
            return len(value)
        if kind is int:
            return _digits(value)
        if kind in _SCALARS:
            return 1
        if isinstance(value, str | bytes):  # `Markup`
            return len(value)
        if not isinstance(value, _CONTAINERS):
            return 1
        total, stack = 0, [value]
        while stack and total <= MAX_PROMPT_CHARS:
            item = stack.pop()
            self.tick(len(item) // MEASURED_PER_STEP + 1)
            total += len(item) + 2
            for element in itertools.chain.from_iterable(item.items()) if isinstance(item, dict) else item:
                kind = type(element)
                if kind is str:
                    total += len(element)
                elif kind in _SCALARS:
                    total += 1 if kind is not int else _digits(element)
                elif isinstance(element, _CONTAINERS):
                    stack.append(element)
                else:
                    total += self.size(element)
        return total

    def check(self, size: int, what: object) -> None:
        """Refuse to make a value of `size` by `what`."""
        if size > MAX_PROMPT_CHARS:
            raise TemplateLimit(
                f"{what} would make a value of about {size:,} characters or items, over the limit of "
                f"{MAX_PROMPT_CHARS:,} ({_LIMITS})"
            )

    def check_int(self, digits: int, what: object) -> None:
        if digits > MAX_INT_DIGITS:
            raise TemplateLimit(
                f"{what} would make an integer of about {digits:,} digits, over the limit of {MAX_INT_DIGITS:,}"
            )

    def given(self, values: Iterable[Any], what: object) -> None:
        """Check what an operation is given (a value past the limit was built from literals)."""
        for value in values:
            if type(value) not in _SCALARS:
                self.check(self.size(value), what)

    def make(self, value: Any, what: object) -> Any:
        """`value`, counted as made by `what`: within the limit for one value and for all."""
        kind = type(value)
        if kind is int or (isinstance(value, int) and kind is not bool):
            self.check_int(_digits(value), what)
            return value
        if kind in _SCALARS or not isinstance(value, _MADE):
            return value
        size = len(value) if kind is str else self.size(value)
        self.check(size, what)
        self.made += size
        if self.made > MAX_TEMPLATE_MADE:
            raise TemplateLimit(
                f"the template makes more than {MAX_TEMPLATE_MADE:,} characters and items in all ({_LIMITS})"
            )
        return value

    def counted(self, items: Iterable[Any], weight: int = 1) -> Iterator[Any]:
        """`items`, `weight` steps each."""
        for item in items:
            self.steps += weight
            if self.steps > self.next_check:
                self._check()
            yield item


_current: contextvars.ContextVar[Budget | None] = contextvars.ContextVar("template_budget", default=None)


def _budget() -> Budget:
    """The budget of the rendering in progress (outside `render()`, a fresh one: sizes still checked)."""
    return _current.get() or Budget()


# ----------------------------------------------------------------------------- predicting sizes


def _percent(budget: Budget, template: str, args: Any) -> int:
    """An upper bound on the length of `template % args`."""
    values = args if isinstance(args, tuple) else (args,)
    if isinstance(args, dict):
        values = tuple(args.values())
    fields = _PERCENT.findall(template)
    widths = sum(int(n) for field in fields for n in field if n.isdigit())
    if any("*" in field for field in fields):
        widths += sum(abs(v) for v in values if isinstance(v, int))
    largest = max((budget.size(v) for v in values), default=0)
    return len(template) + widths + len(fields) * max(largest, 24)


def _format(budget: Budget, template: str, args: tuple, kwargs: dict) -> int:
    """An upper bound on the length of `template.format(*args, **kwargs)`."""
    values = [*args, *kwargs.values()]
    fields = [spec or "" for _, name, spec, _ in string.Formatter().parse(template) if name is not None]
    widths = sum(int(n) for spec in fields for n in _NUMBER.findall(spec))
    if any("{" in spec for spec in fields):
        widths += sum(abs(v) for v in values if isinstance(v, int))
    largest = max((budget.size(v) for v in values), default=0)
    return len(template) + widths + len(fields) * max(largest, 24)


def _replaced(text: str | bytes, old: Any, new: Any, count: Any = -1) -> int:
    if not isinstance(old, str | bytes) or not isinstance(new, str | bytes):
        return len(text)
    found = text.count(old) if old else len(text) + 1
    if isinstance(count, int) and count >= 0:
        found = min(found, count)
    return len(text) + found * max(len(new) - len(old), 0)


def _joined(budget: Budget, separator: Any, items: list) -> int:
    return sum(budget.size(item) for item in items) + len(str(separator)) * max(len(items) - 1, 0)


def _width(value: Any) -> int:
    return value if isinstance(value, int) else 0


def _str_method(budget: Budget, text: str | bytes, name: str, args: tuple, kwargs: dict) -> tuple[int, tuple]:
    """The size a method of a string will make (0: nothing beyond its input), and the arguments to
    call it with (a `join`'s items, read once to be measured)."""
    if name in ("ljust", "rjust", "center", "zfill"):
        return max(len(text), _width(args[0] if args else kwargs.get("width"))), args
    if name == "expandtabs":
        tabsize = args[0] if args else kwargs.get("tabsize", 8)
        return len(text) + text.count("\t" if isinstance(text, str) else b"\t") * max(_width(tabsize), 0), args
    if name == "replace" and len(args) >= 2:
        return _replaced(text, *args[:3]), args
    if name == "join" and args:
        items = list(budget.counted(args[0]))
        return _joined(budget, text, items), (items,)
    if name == "translate" and args and isinstance(args[0], dict):
        longest = max((budget.size(v) for v in args[0].values()), default=1)
        return len(text) * max(longest, 1), args
    if name in ("format", "format_map") and isinstance(text, str):
        mapping = args[0] if name == "format_map" and args else kwargs
        return _format(budget, text, () if name == "format_map" else args, dict(mapping)), args
    return 0, args


def _call_size(budget: Budget, function: Any, args: tuple, kwargs: dict) -> tuple[int, tuple]:
    """What a call will make, predicted from its arguments, and the arguments to call it with."""
    target = getattr(function, "__wrapped__", function)  # the sandbox wraps `str.format`
    owner, name = getattr(target, "__self__", None), getattr(target, "__name__", "")
    if isinstance(owner, str | bytes):
        return _str_method(budget, owner, name, args, kwargs)
    if isinstance(owner, int) and name == "to_bytes":
        return _width(args[0] if args else kwargs.get("length", 1)), args
    if name == "generate_lorem_ipsum":  # the `lipsum` global: n paragraphs of up to `max` words
        given = dict(zip(("n", "html", "min", "max"), args, strict=False)) | kwargs
        return _width(given.get("n", 5)) * _width(given.get("max", 100)) * 12, args
    return 0, args


def _filter_size(budget: Budget, name: str, value: Any, args: tuple, kwargs: dict) -> tuple[int, Any]:
    """What filter `name` will make of `value`, predicted, and the value to give it."""
    text = value if isinstance(value, str) else str(value) if name in ("indent", "wordwrap", "center") else None

    def arg(index: int, key: str, default: Any) -> Any:
        return args[index] if len(args) > index else kwargs.get(key, default)

    if name == "center" and text is not None:
        return max(len(text), _width(arg(0, "width", 80))), value
    if name == "indent" and text is not None:
        width = arg(0, "width", 4)
        return len(text) + (text.count("\n") + 1) * (len(width) if isinstance(width, str) else _width(width)), value
    if name == "wordwrap" and text is not None:
        wrap = arg(2, "wrapstring", None) or "\n"
        lines = len(text) // max(_width(arg(0, "width", 79)), 1) + text.count(" ") + text.count("\n") + 1
        return len(text) + lines * len(str(wrap)), value
    if name == "replace" and isinstance(value, str) and len(args) >= 2:
        return _replaced(value, *args[:3]), value
    if name == "join":
        items = list(budget.counted(value))
        return _joined(budget, arg(0, "d", ""), items), items
    if name == "format" and isinstance(value, str):
        return _percent(budget, value, kwargs or args), value
    if name in ("batch", "slice"):
        return budget.size(value) + _width(arg(0, "linecount" if name == "batch" else "slices", 0)), value
    if name == "tojson":
        indent = _width(arg(0, "indent", 0))
        return budget.size(value) * (1 + indent * _nesting(value)), value
    if name == "sum":
        items = list(budget.counted(value))
        total = sum(budget.size(item) for item in items)
        budget.tick(len(items) * total // 1000)  # adding sequences copies the sum so far each time
        return total, items
    return 0, value


def _nesting(value: Any) -> int:
    """How deeply lists and dicts nest in `value` (it has been measured: it holds at most the limit)."""
    depth, level = 0, [value]
    while level:
        depth += 1
        level = [
            element
            for item in level
            if isinstance(item, _CONTAINERS)
            for element in (item.values() if isinstance(item, dict) else item)
            if isinstance(element, _CONTAINERS)
        ]
    return depth


# ----------------------------------------------------------------------------- the environment


class _BoundedCode(CodeGenerator):
    """jinja2's code generator with every loop's items counted and every `~` measured."""

    def visit_For(self, node: nodes.For, frame: Frame) -> None:
        """`for x in environment.loop_items(ITEMS, WEIGHT)`: an iteration costs a step per node of the body."""
        weight = 1 + sum(1 + sum(1 for _ in part.find_all(nodes.Node)) for part in node.body)
        counted = copy(node)
        counted.iter = nodes.Call(
            nodes.EnvironmentAttribute("loop_items"), [node.iter, nodes.Const(weight)], [], None, None
        )
        counted.iter.set_lineno(node.iter.lineno)
        super().visit_For(counted, frame)

    def visit_Concat(self, node: nodes.Concat, frame: Frame) -> None:
        self.write("environment.concatenate((")
        for part in node.nodes:
            self.visit(part, frame)
            self.write(", ")
        self.write("), context.eval_ctx.autoescape)")


class BoundedTemplate(jinja2.Template):
    """A template whose `render()` keeps within the bounds of its `BoundedEnvironment`."""

    def render(self, *args: Any, **kwargs: Any) -> str:
        token = _current.set(Budget())
        try:
            parts: list[str] = []
            length = 0
            stream = self.generate(*args, **kwargs)
            for part in stream:
                length += len(part)
                if length > MAX_PROMPT_CHARS:  # raised where the template wrote the part, at its line
                    stream.throw(TemplateLimit(f"the prompt is longer than {MAX_PROMPT_CHARS:,} characters"))
                parts.append(part)
            return "".join(parts)
        finally:
            _current.reset(token)


def _bounded_filter(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
    """Filter `function` with what it is given measured, what it will make predicted and what it made counted."""
    skip = 1 if getattr(function, "jinja_pass_arg", None) is not None else 0  # the context, eval context or env
    what = f"the filter `{name}`"

    @wraps(function)
    def bounded(*args: Any, **kwargs: Any) -> Any:
        budget = _budget()
        budget.tick(CALL_STEPS)
        passed, value, rest = args[:skip], args[skip], args[skip + 1 :]
        budget.given((value, *rest, *kwargs.values()), what)
        size, value = _filter_size(budget, name, value, rest, kwargs)
        budget.check(size, what)
        return budget.make(function(*passed, value, *rest, **kwargs), what)

    return bounded


class _Calling:
    """`calling NAME`, for a message, made only when one is."""

    __slots__ = ("function",)

    def __init__(self, function: Any) -> None:
        self.function = function

    def __str__(self) -> str:
        return f"calling `{getattr(self.function, '__name__', type(self.function).__name__)}`"


_OPERATORS = {operator: f"`{operator}`" for operator in ("+", "-", "*", "/", "//", "%", "**")}


class BoundedEnvironment(SandboxedEnvironment):
    """jinja2's sandbox with bounds on what one rendering makes and how long it takes."""

    code_generator_class = _BoundedCode
    template_class = BoundedTemplate
    intercepted_binops = frozenset({"+", "-", "*", "/", "//", "%", "**"})

    def __init__(self, **options: Any) -> None:
        super().__init__(finalize=self._finalize, **options)
        self.filters = {name: _bounded_filter(name, f) for name, f in self.filters.items()}
        self.concat = self._concat  # joins what a macro, block or `{% set %}` rendered

    def loop_items(self, items: Iterable[Any], weight: int) -> Iterator[Any]:
        return _budget().counted(items, weight)

    def get_template(self, *args: Any, **kwargs: Any) -> jinja2.Template:
        _budget().tick(CALL_STEPS)  # `{% include %}`, `{% import %}` and `{% extends %}` come through here
        return super().get_template(*args, **kwargs)

    def getattr(self, obj: Any, attribute: str) -> Any:
        _budget().tick()
        return super().getattr(obj, attribute)

    def getitem(self, obj: Any, argument: Any) -> Any:
        _budget().tick()
        return super().getitem(obj, argument)

    def _finalize(self, value: Any) -> Any:
        """A value about to be written, no larger than a value may be."""
        kind = type(value)
        if kind in _SCALARS or (kind is str and len(value) <= MAX_PROMPT_CHARS):
            return value
        budget = _budget()
        budget.check(budget.size(value), "writing it")
        return value

    def _concat(self, parts: Iterable[str]) -> str:
        budget = _budget()
        parts = list(parts)
        budget.check(sum(map(len, parts)), "the text rendered here")
        return budget.make("".join(parts), "the text rendered here")

    def concatenate(self, parts: tuple, autoescape: bool) -> str:
        """`a ~ b ~ ...`, measured before the parts are turned into text."""
        budget = _budget()
        budget.tick(CALL_STEPS)
        budget.check(sum(budget.size(part) for part in parts), "`~`")
        return budget.make((markup_join if autoescape else str_join)(parts), "`~`")

    def call_binop(self, context: Context, operator: str, left: Any, right: Any) -> Any:
        budget = _budget()
        budget.tick(CALL_STEPS)
        what = _OPERATORS[operator]
        budget.given((left, right), what)
        if operator == "*":
            count, sequence = (left, right) if isinstance(left, int) else (right, left)
            if isinstance(sequence, _SEQUENCES) and isinstance(count, int):
                budget.check(budget.size(sequence) * max(count, 0), what)
            elif isinstance(left, int) and isinstance(right, int):
                budget.check_int(_digits(left) + _digits(right), what)
        elif operator == "**" and isinstance(left, int) and isinstance(right, int) and abs(left) > 1 and right > 0:
            budget.check_int(int(math.log10(abs(left)) * right) + 1, what)
        elif operator == "%" and isinstance(left, str):
            budget.check(_percent(budget, left, right), what)
        return budget.make(super().call_binop(context, operator, left, right), what)

    def call(__self, __context: Context, __obj: Any, *args: Any, **kwargs: Any) -> Any:
        budget = _budget()
        budget.tick(CALL_STEPS)
        if isinstance(__obj, LoopContext):  # `loop(children)` in a recursive loop: its items are counted too
            args = tuple(budget.counted(a) for a in args)
        what = _Calling(__obj)
        budget.given((*args, *kwargs.values()), what)
        size, args = _call_size(budget, __obj, args, kwargs)
        budget.check(size, what)
        result = super().call(__context, __obj, *args, **kwargs)
        owner = getattr(__obj, "__self__", None)
        if isinstance(owner, list | dict | set):  # `append`, `extend`, `update` grow what they are called on
            budget.check(len(owner), what)
        return budget.make(result, what)
