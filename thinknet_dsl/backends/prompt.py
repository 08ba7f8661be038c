"""Think_Net prompts: the paper's input JSON for each task word, and the prompt text around it.

The input JSON has exactly the paper's keys, in its order (`PromptEmitter.input`). The prompt
is rendered from the jinja2 templates shipped in the top-level `templates/` (found by
`resources.data_folder`), which a user directory may override file by file. Template names are
paths inside these folders only: a name with `..`, a leading `/`, a backslash or a drive letter
is refused, and a user's file is read only when its real path is inside the folder, with the size
limit. Templates run sandboxed with `StrictUndefined`, bounded in what they make and how long they
take (`sandbox`); every template problem becomes a `TemplateProblem` naming the template file and
line. A prompt holds only the task's neighbourhood: the task, its subtasks, their parameters and
its examples; and, for one node (`example.NodeView`), what its patterns fix to its values, a reply
filled with them and the problem's objects its steps can take. The same folders hold the
runtime's messages (`MESSAGE_TEMPLATES`: the repair prompt and the feedback), which
`render_template` renders the same way."""

from __future__ import annotations

import hashlib
import json
import os
import traceback
from collections.abc import Callable, Collection, Mapping
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import jinja2
from jinja2.loaders import split_template_path
from jinja2.sandbox import SandboxedEnvironment

from thinknet_dsl.backends.errors import BackendError
from thinknet_dsl.backends.example import NodeView
from thinknet_dsl.backends.manifest import Manifest
from thinknet_dsl.backends.sandbox import BoundedEnvironment, TemplateLimit
from thinknet_dsl.backends.schema import subtask_description, subtask_params
from thinknet_dsl.backends.targets import Emitted, Job, target
from thinknet_dsl.backends.templates import shipped_folder
from thinknet_dsl.base.fileio import read_text
from thinknet_dsl.base.output import make_folder
from thinknet_dsl.base.project import printable, template_name_problem
from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.model import calls, ir, patterns
from thinknet_dsl.model.lookup import UnknownName, find_problem, find_task

TASK_TEMPLATE = "task.j2"
MANAGER_TEMPLATE = "manager.j2"
REPAIR_TEMPLATE = "repair.j2"
FEEDBACK_TEMPLATE = "feedback.j2"

#: The variables every template is rendered with (see `PromptEmitter.context`).
TEMPLATE_VARIABLES = frozenset(
    {
        "domain",
        "task",
        "introduction",
        "input_json",
        "output_example",
        "fixed",
        "objects",
        "steps",
        "rules",
        "until",
        "recursive",
        "clarify",
        "examples",
        "problem",
    }
)

#: The shipped templates that are not prompts but messages the runtime adds to a node's conversation
#: (`runtime.feedback`), with the variables each is rendered with: `findings`, a list of findings
#: (`code`, `message`, `span`, `help`, `text`).
MESSAGE_TEMPLATES = {REPAIR_TEMPLATE: frozenset({"findings"}), FEEDBACK_TEMPLATE: frozenset({"findings"})}

_WIDTH = 100
#: The width of the input JSON in a prompt and its file: fewer, longer lines (less indentation).
INPUT_WIDTH = 140


class TemplateProblem(BackendError):
    """A prompt template that is missing, malformed or fails to render; `str()` is the message."""

    def __init__(self, message: str, template: str | None = None, line: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.template = template
        self.line = line

    def __str__(self) -> str:
        return self.message


class PackageTemplates(jinja2.BaseLoader):
    """The templates shipped with tnetc (`resources.data_folder("templates")`)."""

    def __init__(self) -> None:
        self.root = shipped_folder()

    def get_source(self, environment: jinja2.Environment, template: str) -> tuple[str, str, Callable[[], bool]]:
        path = self.root.joinpath(*split_template_path(template))  # no `..`: TemplateNotFound
        if not path.is_file():
            raise jinja2.TemplateNotFound(template)
        return path.read_text(encoding="utf-8"), str(path), lambda: True

    def list_templates(self) -> list[str]:
        return sorted(entry.name for entry in self.root.iterdir() if entry.name.endswith(".j2"))


def _mtime(path: str) -> int | None:
    try:
        return os.stat(path).st_mtime_ns
    except OSError:
        return None


class FolderTemplates(jinja2.BaseLoader):
    """The templates of a user's folder: only files whose real path (every link followed) is inside
    it, read with the size limit (`fileio.read_text`); reloaded when their file changes."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.real = Path(os.path.realpath(folder))

    def get_source(self, environment: jinja2.Environment, template: str) -> tuple[str, str, Callable[[], bool]]:
        path = os.path.join(self.folder, *split_template_path(template))  # no `..`: TemplateNotFound
        real = os.path.realpath(path)
        if not Path(real).is_relative_to(self.real) or not os.path.exists(real):
            raise jinja2.TemplateNotFound(template)
        stamp = _mtime(real)
        try:
            text = read_text(real, encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            reason = getattr(error, "strerror", None) or error
            raise TemplateProblem(f"{path}: cannot read the template: {reason}", path) from None
        return text, os.path.normpath(path), lambda: _mtime(real) == stamp

    def list_templates(self) -> list[str]:
        return sorted(
            Path(parent, name).relative_to(self.folder).as_posix()
            for parent, _, names in os.walk(self.folder)
            for name in names
        )


def shipped_templates() -> list[str]:
    """Names of the templates shipped with tnetc."""
    return PackageTemplates().list_templates()


def template_variables(name: str | None = None) -> frozenset[str]:
    """The names template `name` is given: a message template's own, else a prompt's."""
    return MESSAGE_TEMPLATES.get(name or "", TEMPLATE_VARIABLES)


@lru_cache(maxsize=8)
def environment(templates: Path | None = None) -> BoundedEnvironment:
    """A sandboxed, strict environment bounded in size and work (`sandbox.BoundedEnvironment`): the
    user's `templates` directory first, then the package's.

    One per folder, shared, so that a template is compiled once per process (about 20 ms), not
    once per emitter; jinja reloads a template whose file changed."""
    loaders: list[jinja2.BaseLoader] = [PackageTemplates()]
    if templates is not None:
        loaders.insert(0, FolderTemplates(templates))
    return BoundedEnvironment(
        loader=jinja2.ChoiceLoader(loaders),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def _template_frame(error: BaseException) -> tuple[str | None, int | None]:
    """The innermost template file and line in a rendering error's traceback."""
    frames = [
        frame
        for frame in traceback.extract_tb(error.__traceback__)
        if frame.name in ("top-level template code", "template") or frame.name.startswith("block ")
    ]
    return (frames[-1].filename, frames[-1].lineno) if frames else (None, None)


def _template_problem(error: Exception, name: str, given: Collection[str] = TEMPLATE_VARIABLES) -> TemplateProblem:
    """A `TemplateProblem` for a jinja error met while loading or rendering template `name` (given `given`)."""
    if isinstance(error, jinja2.TemplateSyntaxError):
        file, line = error.filename or error.name or name, error.lineno
        return TemplateProblem(f"{file}:{line}: template syntax error: {error.message}", file, line)
    file, line = _template_frame(error)
    if isinstance(error, jinja2.TemplateNotFound):
        text = f"template `{error.name}` not found"
    elif isinstance(error, jinja2.UndefinedError):
        text = f"{error.message}; templates receive {', '.join(sorted(given))}"
    elif isinstance(error, TemplateLimit):
        text = str(error)
    else:
        text = f"{type(error).__name__}: {error}"
    if file is None:
        return TemplateProblem(f"{name}: {text}", name)
    return TemplateProblem(f"{file}:{line}: {text}", file, line)


def _load(env: jinja2.Environment, name: str) -> jinja2.Template:
    """Template `name` compiled; `jinja2.TemplateNotFound` if no folder has it, else any failure a `TemplateProblem`."""
    try:
        return env.get_template(name)
    except jinja2.TemplateNotFound:
        raise
    except jinja2.TemplateError as error:
        raise _template_problem(error, name) from None
    except (RecursionError, SyntaxError) as error:  # nested past what jinja2's parser or Python compiles
        what = error.msg if isinstance(error, SyntaxError) else "maximum recursion depth exceeded"
        raise TemplateProblem(f"template `{name}` nests too deeply to compile: {what}", name) from None


def _render(template: jinja2.Template, variables: Mapping[str, Any], name: str) -> str:
    try:
        return template.render(variables)
    except TemplateProblem:  # an included template that cannot be read
        raise
    except Exception as error:  # a user template may fail in any way; report where
        raise _template_problem(error, template.name or name, variables) from None


def _not_found(name: str, templates: Path | None, env: jinja2.Environment, set_by: str = "") -> TemplateProblem:
    where = [str(templates)] if templates is not None else []
    where.append(str(PackageTemplates().root))
    hint = did_you_mean(name, env.list_templates())
    text = f"template `{name}`{set_by} not found in {' or '.join(where)}"
    return TemplateProblem(text + (f"; {hint}" if hint else ""), name)


def render_template(name: str, variables: Mapping[str, Any], templates: Path | None = None) -> str:
    """Template `name` rendered with `variables`, found as prompts' are (the user's `templates` folder
    first, then the package's) and as bounded; any failure is a `TemplateProblem` naming its file and line."""
    env = environment(templates)
    try:
        template = _load(env, name)
    except jinja2.TemplateNotFound:
        raise _not_found(name, templates, env) from None
    return _render(template, variables, name)


def pretty_json(value: Any, indent: int = 0, column: int | None = None, width: int = _WIDTH) -> str:
    """JSON that keeps a value on one line when it fits `width` columns (with a trailing comma), else lays it out.

    `indent` is the indentation of the value's lines, `column` where its first line starts.
    """
    flats: dict[int, str] = {}
    _flat(value, flats)
    return _layout(value, indent, column, flats, width)


def _flat(value: Any, flats: dict[int, str]) -> str:
    """`json.dumps(value)`, built from its parts so that each part's text is computed once."""
    if isinstance(value, dict):
        text = "{" + ", ".join(f"{_scalar(k)}: {_flat(v, flats)}" for k, v in value.items()) + "}"
    elif isinstance(value, list):
        text = "[" + ", ".join(_flat(v, flats) for v in value) + "]"
    else:
        return _scalar(value)
    flats[id(value)] = text
    return text


_ENCODER = json.JSONEncoder(ensure_ascii=False)


def _scalar(value: Any) -> str:
    return _ENCODER.encode(value)


def _layout(value: Any, indent: int, column: int | None, flats: dict[int, str], width: int) -> str:
    flat = flats.get(id(value)) or _scalar(value)
    if (indent if column is None else column) + len(flat) < width or not isinstance(value, dict | list) or not value:
        return flat
    inner = indent + 2
    if isinstance(value, dict):
        keys = [_scalar(k) + ": " for k in value]
        lines = [k + _layout(v, inner, inner + len(k), flats, width) for k, v in zip(keys, value.values(), strict=True)]
        brackets = "{}"
    elif any(isinstance(v, dict | list) for v in value):
        lines = [_layout(v, inner, None, flats, width) for v in value]
        brackets = "[]"
    else:  # scalars: as many to a line as fit
        lines = [""]
        for item in (_scalar(v) for v in value):
            if lines[-1] and inner + len(lines[-1]) + len(item) + 3 > width:
                lines.append("")
            lines[-1] += (", " if lines[-1] else "") + item
        brackets = "[]"
    body = ",\n".join(" " * inner + line for line in lines)
    return f"{brackets[0]}\n{body}\n{' ' * indent}{brackets[1]}"


def placeholder(param: ir.Param) -> str:
    """A task parameter's value at compile time: `<type> description`, noting a default."""
    text = f"<{param.type}> {param.description}".strip()
    return text if param.default is None else f"{text} (default: {json.dumps(param.default, ensure_ascii=False)})"


def _param_entry(param: ir.Param) -> dict:
    entry: dict[str, Any] = {"type": str(param.type), "description": param.description}
    if param.default is not None:
        entry["default"] = param.default
    return entry


def _sequence(steps: list[dict]) -> str:
    """A reply laid out one step to a line."""
    lines = ",\n".join("  " + json.dumps(step, ensure_ascii=False) for step in steps)
    return '{"subtask_sequence": [\n' + lines + "\n]}" if steps else '{"subtask_sequence": []}'


class PromptEmitter:
    """Think_Net inputs and prompts of one knowledge base, optionally for one problem."""

    def __init__(self, kb: ir.KnowledgeBase, problem: str | None = None, templates: Path | None = None) -> None:
        self.kb = kb
        self.problem = find_problem(kb, problem)
        self.templates = templates
        self._examples: dict[str, list[ir.Example]] = {}
        for example in kb.examples:
            self._examples.setdefault(example.task.name, []).append(example)
        self._chosen = self._template_choices()
        self._loaded: dict[str, jinja2.Template] = {}
        self._problem_context = self._problem_view()
        self._task_contexts: dict[str, dict] = {}
        self._views: dict[str, NodeView] = {}

    # ------------------------------------------------------------------ templates

    @cached_property
    def env(self) -> SandboxedEnvironment:
        return environment(self.templates)

    def _template_choices(self) -> dict[str, tuple[str, ir.Node | None]]:
        """Template name per task word, with the declaration that set it (None for a default)."""
        chosen: dict[str, tuple[str, ir.Node | None]] = dict.fromkeys(self.kb.manager_tasks, (MANAGER_TEMPLATE, None))
        setters: list[ir.Planner | ir.Manager] = [*self.kb.planners.values(), *self.kb.managers]
        for setter in setters:
            if setter.template:
                chosen.update(dict.fromkeys((ref.name for ref in setter.tasks), (setter.template, setter)))
        return chosen

    def template_name(self, task: str) -> str:
        return self._chosen.get(task, (TASK_TEMPLATE, None))[0]

    def _template(self, task: str) -> jinja2.Template:
        name, setter = self._chosen.get(task, (TASK_TEMPLATE, None))
        if (problem := template_name_problem(name)) is not None:  # `tnetc check` reports it too (TN005)
            raise TemplateProblem(f"template `{printable(name)}`{self._set_by(setter)} {problem}", name)
        if name not in self._loaded:
            try:
                self._loaded[name] = _load(self.env, name)
            except jinja2.TemplateNotFound as error:
                raise _not_found(name, self.templates, self.env, self._set_by(setter)) from error
        return self._loaded[name]

    @staticmethod
    def _set_by(setter: ir.Node | None) -> str:
        if isinstance(setter, ir.Planner):
            return f" (set by planner `{setter.name}` at {setter.span})"
        if isinstance(setter, ir.Manager):
            return f" (set by the manager at {setter.span})"
        return ""

    # ------------------------------------------------------------------ the input JSON

    def input(self, task: str, values: dict | None = None) -> dict:
        """The paper's input JSON for `task`; `values` are the node's parameter values."""
        decl = find_task(self.kb, task)
        names = [s.name for s in decl.subtasks]
        sequences: dict[tuple[str, ...], None] = {}
        for pattern in decl.sequences:
            try:
                found = patterns.examples(pattern)
            except patterns.PatternTooLarge as error:
                raise BackendError(f"{pattern.span}: a sequence of task `{task}` is too large: {error}") from None
            sequences.update(dict.fromkeys(tuple(e) for e in found))
        return {
            "task": task,
            "introduction": decl.doc,
            "task_parameters": self._task_parameters(decl, values),
            "possible_subtasks": names,
            "subtask_descriptions": {s.name: subtask_description(self.kb, s) for s in decl.subtasks},
            "subtask_parameters": {n: {p.name: _param_entry(p) for p in subtask_params(self.kb, n)} for n in names},
            "possible_subtask_sequences": [list(s) for s in sequences],
        }

    def _task_parameters(self, decl: ir.Task, values: dict | None) -> dict:
        if values is None:
            return {p.name: placeholder(p) for p in decl.params}
        known = {p.name: p for p in decl.params}
        for name in values:
            if name not in known:
                hint = did_you_mean(name, known)
                raise UnknownName(f"task `{decl.name}` has no parameter `{name}`" + (f"; {hint}" if hint else ""))
        return {
            p.name: values[p.name] if p.name in values else p.default if p.default is not None else placeholder(p)
            for p in decl.params
        }

    # ------------------------------------------------------------------ the prompt

    def _problem_view(self) -> dict | None:
        if self.problem is None:
            return None
        objects = [
            {"name": name, "type": decl.type.name, "description": decl.description, "aliases": list(decl.aliases)}
            for name, decl in self.problem.instances().items()
        ]
        return {"name": self.problem.name, "description": self.problem.description, "objects": objects}

    def view(self, task: str) -> NodeView:
        """What the prompts of `task`'s nodes are made from, made once per task."""
        if task not in self._views:
            try:
                self._views[task] = NodeView(self.kb, find_task(self.kb, task), self.problem)
            except patterns.PatternTooLarge as error:
                raise BackendError(f"the sequences of task `{task}` are too large: {error}") from None
        return self._views[task]

    def _objects(self, view: NodeView, values: dict | None) -> list[dict]:
        """The objects this node's subtasks can take, copies of one counted declaration together."""
        if self.problem is None:
            return []
        instances = self.problem.instances()
        groups: list[dict] = []
        for name in view.objects(values):
            decl = instances[name]
            if groups and groups[-1]["decl"] is decl:
                groups[-1]["names"].append(name)
                continue
            entry = {"names": [name], "type": decl.type.name, "description": decl.description}
            groups.append({**entry, "aliases": list(decl.aliases), "decl": decl})
        return [{k: v for k, v in group.items() if k != "decl"} for group in groups]

    def _node_context(self, task: str, data: dict) -> dict:
        """The template variables that depend on the node's values (`data["task_parameters"]`)."""
        view, values = self.view(task), data["task_parameters"]
        first = next((s for s in data["possible_subtask_sequences"] if s), [])
        return {
            "output_example": _sequence(view.reply(first, values)),
            "fixed": view.fixed(values),
            "objects": self._objects(view, values),
        }

    def _example_view(self, example: ir.Example) -> dict:
        steps = [calls.step_of(c.name, subtask_params(self.kb, c.name), c.args) for c in example.output]
        given = {"task": example.task.name, "task_parameters": dict(example.input)}
        return {
            "name": example.name,
            "doc": example.doc,
            "input_json": json.dumps(given, ensure_ascii=False),
            "output_json": _sequence(steps),
        }

    def _task_context(self, task: str, data: dict) -> dict:
        """The template variables that do not depend on the node's values, made once per task."""
        if task not in self._task_contexts:
            decl = find_task(self.kb, task)
            low, high = patterns.length_bounds(decl.sequences)
            self._task_contexts[task] = {
                "domain": {"name": self.kb.domain.name, "description": self.kb.domain.description},
                "task": task,
                "introduction": decl.doc,
                "steps": {"min": low, "max": high},
                "rules": list(decl.rules),
                "until": decl.until,
                "recursive": task in data["possible_subtasks"],
                "clarify": [{"param": c.param, "text": c.text} for c in decl.clarify],
                "examples": [self._example_view(e) for e in self._examples.get(task, ())],
                "problem": self._problem_context,
            }
        return self._task_contexts[task]

    def context(self, task: str, data: dict, input_json: str | None = None) -> dict:
        """The template variables (`TEMPLATE_VARIABLES`) for `task` with input JSON `data`
        (`input_json`: its text, when already laid out)."""
        return {
            **self._task_context(task, data),
            **self._node_context(task, data),
            "input_json": input_json or pretty_json(data, width=INPUT_WIDTH),
        }

    def prompt(
        self, task: str, values: dict | None = None, data: dict | None = None, input_json: str | None = None
    ) -> str:
        """The full prompt text for `task` (`data`, `input_json`: its input JSON, when already built)."""
        data = data if data is not None else self.input(task, values)
        return _render(self._template(task), self.context(task, data, input_json), self.template_name(task))

    # ------------------------------------------------------------------ files

    def made_from(self, task: str, data: dict, made_with: str) -> str:
        """The digest of all the prompt and input JSON of `task` are made from: its template's
        name, its input JSON `data`, the other template variables but the problem's, and
        `made_with`, which stands for the rest (`_made_with`)."""
        variables = {**self._task_context(task, data), **self._node_context(task, data), "problem": None}
        return hashlib.sha256(json.dumps([made_with, self.template_name(task), data, variables]).encode()).hexdigest()

    def _made_with(self, manifest: Manifest) -> str:
        """The digest of what every prompt is made from: tnetc, every template and the problem."""
        return hashlib.sha256(json.dumps([manifest.made_with, self._problem_context]).encode()).hexdigest()

    def emit(self, out: Path, manifest: Manifest | None = None) -> list[Path]:
        """Write the input JSON and prompt of every task word, and `index.json`; return the paths
        written. With a `manifest` of the last compile into `out`, a task word made from what it
        was made from then, whose files are as they were written, is not rendered again, and a file
        that would be written with the bytes it holds is not rewritten."""
        make_folder(out)
        outputs = manifest or Manifest(out)
        made_with = self._made_with(outputs) if outputs.keeps else ""
        entries: list[dict] = []
        for task in self.kb.tasks:
            data = self.input(task)
            names = (f"{task}.json", f"{task}.prompt.txt")
            key = self.made_from(task, data, made_with) if outputs.keeps else ""
            if not outputs.kept(task, key, names):
                text = pretty_json(data, width=INPUT_WIDTH)
                outputs.write(names[0], text + "\n")
                outputs.write(names[1], self.prompt(task, data=data, input_json=text))
                outputs.made(task, key)
            entries.append({"task": task, "template": self.template_name(task), "input": names[0], "prompt": names[1]})
        problem = self.problem.name if self.problem else None
        index = {"domain": self.kb.domain.name, "problem": problem, "tasks": entries}
        outputs.write("index.json", json.dumps(index, indent=2, ensure_ascii=False) + "\n")
        return outputs.written


def thinknet_input(kb: ir.KnowledgeBase, task: str, values: dict | None = None) -> dict:
    """The paper's input JSON for `task` (placeholders for its parameters unless `values`)."""
    return PromptEmitter(kb).input(task, values)


def render_prompt(
    kb: ir.KnowledgeBase,
    task: str,
    *,
    values: dict | None = None,
    problem: str | None = None,
    templates: Path | None = None,
) -> str:
    """The full prompt for `task`, from the shipped templates or the user's `templates` directory."""
    return PromptEmitter(kb, problem, templates).prompt(task, values)


@target("prompt", "the Think_Net prompt of every task word: its input JSON, the rendered text, an index")
def prompt_target(job: Job) -> Emitted:
    return Emitted(emit_prompts(job.kb, job.out, problem=job.problem, templates=job.templates, manifest=job.manifest))


def emit_prompts(
    kb: ir.KnowledgeBase,
    out: Path,
    *,
    problem: str | None = None,
    templates: Path | None = None,
    manifest: Manifest | None = None,
) -> list[Path]:
    """Write `<Task>.json`, `<Task>.prompt.txt` per task word and `index.json` into `out`; return
    the paths written (with a `manifest`, those that changed: `PromptEmitter.emit`)."""
    return PromptEmitter(kb, problem, templates).emit(out, manifest)
