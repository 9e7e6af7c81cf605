"""The docs' generated tables: env arguments, actions, observations, rewards, info keys, CLIs.

Every table comes from the code's own declarations: ``EnvConfig``'s field docstrings, the
observation layout, ``task``' reward, failure and info docs, the registered ids and the
argument parsers of train.py and evaluate.py. A docs page asks for a table with a marker line::

    <!-- husky-gym: arguments HuskyWalk-v1 -->

which ``render`` (run by the MkDocs hook ``docs/hooks.py`` on every page) replaces with the
table; an unknown marker is an error, so a broken page fails the build. ``undocumented``
lists every kwarg, info key and CLI flag without documentation (the tests hold it empty).
Nothing here imports MkDocs.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import re
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

from husky_gym.envs import CONTROL_HZ, ENV_IDS, EPISODE_S, LATEST_IDS
from husky_gym.envs.config import ACTION_MODES, EnvConfig
from husky_gym.envs.observation import observation_groups
from husky_gym.envs.task import (
    FAILURE_DOCS,
    FAILURES,
    INFO_DOCS,
    INFO_KEYS,
    REWARD_DOCS,
    REWARD_TERMS,
)
from husky_gym.locomotion.gaits import GAITS

MARKER = re.compile(
    r"^<!--[ \t]*husky-gym:[ \t]*(?P<name>[\w-]+)(?P<args>[^>\n]*?)[ \t]*-->[ \t]*$",
    re.MULTILINE)
LEGS = ("FR", "FL", "BR", "BL")

# The version history of each task (family of ids), newest first.
VERSIONS: dict[str, list[tuple[str, str]]] = {
    "HuskyWalk": [
        ("v1", "The observation's `previous_action` is the action passed to the step that "
               "produced it (v0 shows the action of the step before: "
               "`previous_action_delay=1`)."),
        ("v0", "Initial release."),
    ],
    "HuskyNarrowPath": [
        ("v1", "The observation's `previous_action` is the action passed to the step that "
               "produced it (v0: `previous_action_delay=1`)."),
        ("v0", "Initial release."),
    ],
    "HuskyNarrowPathPush": [
        ("v2", "v1's pushes; the observation's `previous_action` is the action passed to "
               "the step that produced it (v1: `previous_action_delay=1`)."),
        ("v1", "Pushes of 8-12 N for 0.1 s (0.8-1.2 N s), around the impulse (about "
               "1 N s) at which the roll PID survives half the time."),
        ("v0", "Initial release: pushes of 20-30 N for 0.1-0.2 s, which give 0.45-1.4 m/s "
               "of sideways speed and carry every controller measured off the beam."),
    ],
    "HuskyLabTrot": [
        ("v0", "Initial release: the lab's set-up (cross feet, the trot of the thesis' "
               "fig. 6.4 in its firmware's 5-point curves, the support rope lowered over the "
               "first 3 s, the Stabilize base, the EDFs' rotor drag and Mz in the action)."),
    ],
    "HuskyLine": [
        ("v0", "Initial release: a 0.05 m path, starting from a 3 cm stance."),
    ],
    "HuskyNarrowPathSpeed": [
        ("v0", "Initial release: the beam at a commanded speed of 0.1-0.4 m/s, drawn again "
               "every 4-8 s, observed; the reward tracks it; the last action entry moves the "
               "gait's clock."),
    ],
}
# Changes made to every id without a new version number.
ALL_IDS_CHANGES = (
    "a push lasts exactly `push_duration` (before, one 10 ms step more)",
    "the episode ends when the thrust lifts the trunk `max_trunk_rise` above its standing "
    "height (`trunk_high`)",
    "`info[\"roll_error_rate\"]` is new; every `info` has every key on every step, "
    "`failure` included (None while the episode runs)",
    "a `physics_diverged` step reports the last finite state",
    "`render_mode=\"human\"` without a display is an error at `make` (and is not declared "
    "in `metadata[\"render_modes\"]`), an unknown `camera_name` too; frames up to 8192 px "
    "render whole; numpy numbers are accepted for every kwarg",
    "the PID under `base_thrust=\"pid\"` idles at the env's `bias_thrust` (5 N before, the "
    "same at the default)",
    "the MPC under `base_thrust=\"mpc\"` uses the lean rate (`roll_error_rate`) as its "
    "rate state, levels the trunk and solves its QP exactly with DAQP (OSQP before, to "
    "1e-3): agents trained on the earlier MPC base need retraining",
)


# ------------------------------------------------------------------ sources


def field_docs(cls: type = EnvConfig) -> dict[str, str]:
    """Each dataclass field's docstring (the string literal right below it), one line each;
    a field without one maps to ''."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, after in zip(body, [*body[1:], None]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            text = ""
            if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) \
                    and isinstance(after.value.value, str):
                text = " ".join(after.value.value.split())
            docs[node.target.id] = text
    return {f.name: docs.get(f.name, "") for f in dataclasses.fields(cls)}


def parsers() -> dict[str, argparse.ArgumentParser]:
    """The command lines the docs list: ``train`` (train.py) and ``evaluate`` (evaluate.py)."""
    from husky_gym.evaluation.cli import build_parser as evaluate_parser
    from husky_gym.training.driver import build_parser as train_parser

    return {"train": train_parser(), "evaluate": evaluate_parser()}


def flags(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The parser's options, ``--help`` left out."""
    return [a for a in parser._actions
            if a.option_strings and not isinstance(a, argparse._HelpAction)]


def undocumented() -> list[str]:
    """Every env kwarg, info key, reward term, failure and CLI flag without documentation."""
    missing = [f"EnvConfig.{name}" for name, doc in field_docs().items() if not doc]
    missing += [f"info[{key!r}]" for key in INFO_KEYS if not INFO_DOCS.get(key, ("",) * 3)[2]]
    missing += [f"info[{key!r}] is documented but not in INFO_KEYS"
                for key in INFO_DOCS if key not in INFO_KEYS]
    missing += [f"reward term {t!r}" for t in REWARD_TERMS if not REWARD_DOCS.get(t)]
    missing += [f"failure {f!r}" for f in FAILURES if not FAILURE_DOCS.get(f)]
    for prog, parser in parsers().items():
        missing += [f"{prog} {a.option_strings[-1]}" for a in flags(parser)
                    if not (a.help or "").strip()]
    return missing


# ------------------------------------------------------------------ tables


def _code(value: Any) -> str:
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"`{value!r}`"


def _cell(text: str) -> str:
    """One table cell: RST's double backticks as markdown code, pipes escaped."""
    return re.sub(r"``(.+?)``", r"`\1`", text).replace("|", "\\|").replace("\n", " ")


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _config(env_id: str | None) -> EnvConfig:
    if env_id is None:
        return EnvConfig()
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; registered: {sorted(ENV_IDS)}")
    return EnvConfig(**ENV_IDS[env_id])


def arguments_table(env_id: str | None = None) -> str:
    """Every kwarg of ``gym.make(env_id, ...)``: its default for the id and its docstring."""
    cfg, docs = _config(env_id), field_docs()
    registered = ENV_IDS.get(env_id, {}) if env_id else {}
    rows = []
    for f in dataclasses.fields(EnvConfig):
        default = _code(getattr(cfg, f.name))
        if f.name in registered:
            default += " (this id)"
        rows.append((f"`{f.name}`", default, docs[f.name]))
    return _table(("argument", "default", "meaning"), rows)


def action_table(env_id: str | None = None) -> str:
    """The action entries of the id's default action layout, with their scale."""
    cfg = _config(env_id)
    rows, i = [], 0
    if cfg.wrench_size:
        axes = cfg.wrench_axes.split()
        scales = [f"{cfg.wrench_scale[0]:g} N", f"{cfg.wrench_scale[1]:g} N m",
                  f"{cfg.wrench_scale[2]:g} N m", f"{cfg.yaw_torque_scale:g} N m"]
        rows.append((f"0-{cfg.wrench_size - 1}", f"thruster wrench {', '.join(axes)} (trunk "
                     "frame)", ", ".join(scales[:cfg.wrench_size]), "added to the base "
                     "thrust's wrench; the allocation maps the sum to the four EDFs, each in "
                     "[0, 20] N"))
        i += cfg.wrench_size
    if cfg.uses_residual:
        rows.append((f"{i}-{i + 11}", "foot offsets " + ", ".join(LEGS) + " x (x, y, z)",
                     f"{cfg.residual_scale[0]:g} m", "added to the Bezier foot targets in "
                     "the hip frames before IK"))
        i += 12
    if cfg.speed_action:
        rows.append((str(i), "gait speed a", "x (1 + a)", "the gait's clock runs at "
                     "`gait_rate` x (1 + a)"))
    return (f"`Box(-1, 1, ({cfg.action_size},), float32)`, action mode "
            f"`{cfg.action_mode}`, wrench `{cfg.wrench_axes}`. A zero action is the "
            "open-loop gait with the base thrust.\n\n"
            + _table(("index", "entry", "at +1", "effect"), rows))


def action_modes_table() -> str:
    """What each ``action_mode`` (and ``wrench_axes``, ``speed_action``) puts in the action."""
    size = {m: EnvConfig(action_mode=m).action_size for m in ACTION_MODES}
    rows = [("`\"wrench\"`", str(size["wrench"]), "thruster wrench (Fz, Mx, My) times "
             "`wrench_scale`, on top of the base thrust"),
            ("`\"residual\"`", str(size["residual"]), "foot offsets (x, y, z per leg FR FL "
             "BR BL, hip frames) times `residual_scale`; the thrust is the base thrust"),
            ("`\"wrench+residual\"`", str(size["wrench+residual"]), "both, wrench first"),
            ("`wrench_axes=\"Fz Mx My Mz\"`", "+1", "the yaw torque Mz after My, times "
             "`yaw_torque_scale` (the EDFs yaw through their rotor drag, `edf_drag_torque`)"),
            ("`speed_action=True`", "+1", "a last entry a: the gait's clock runs at "
             "`gait_rate` x (1 + a)")]
    return _table(("layout", "size", "meaning"), rows)


def observation_table(env_id: str | None = None) -> str:
    """The observation groups of the id in order, with index ranges, units and bounds."""
    cfg = _config(env_id)
    groups = observation_groups(cfg.action_size, cfg.scene == "beam", cfg.has_speed_command)
    rows, start = [], 0
    for g in groups:
        span = str(start) if g.size == 1 else f"{start}-{start + g.size - 1}"
        rows.append((span, f"`{g.name}`", str(g.size), g.unit, f"[{g.bound[0]:.4g}, "
                     f"{g.bound[1]:.4g}]", f"{g.noise_std:g}", g.description))
        start += g.size
    return (f"`Box(float64)` of size {start}; readings beyond a group's bounds are clipped. "
            "`env.unwrapped.observation_structure` gives the sizes, `observation_units` "
            "the units; the noise column is the standard deviation at "
            "`observation_noise_scale=1`.\n\n"
            + _table(("index", "group", "size", "unit", "bounds", "noise std",
                      "meaning"), rows))


def reward_table() -> str:
    return ("reward = the sum of the terms, each in `info[\"reward_<term>\"]` (the sum "
            "matches the reward to the last bit).\n\n"
            + _table(("term", "value"), [(f"`{t}`", REWARD_DOCS[t]) for t in REWARD_TERMS]))


def failure_table() -> str:
    return ("The episode terminates with `info[\"failure\"]` set to the first that holds, "
            "in this order; truncation is the registered time limit "
            f"({int(EPISODE_S * CONTROL_HZ)} steps = {EPISODE_S:g} s at the default "
            "`frame_skip`).\n\n"
            + _table(("`failure`", "when"), [(f"`{f}`", FAILURE_DOCS[f]) for f in FAILURES]))


def info_table() -> str:
    missing = [k for k in INFO_KEYS if k not in INFO_DOCS]
    if missing:
        raise ValueError(f"info keys {missing} have no entry in INFO_DOCS "
                         "(husky_gym/envs/task.py)")
    rows = [(f"`{k}`", f"`{INFO_DOCS[k][0]}`", INFO_DOCS[k][1], INFO_DOCS[k][2])
            for k in INFO_KEYS]
    return _table(("key", "shape", "unit", "meaning"), rows)


def _task(env_id: str) -> str:
    return env_id.rsplit("-", 1)[0]


def _speed(cfg: EnvConfig) -> str:
    g = GAITS[cfg.gait_name]
    return f"`{cfg.gait_name}`, {g.step_length_m / g.period_s * cfg.gait_rate:.2f} m/s"


def _pushes(cfg: EnvConfig) -> str:
    if cfg.push_magnitude == (0.0, 0.0):
        return "-"
    (f0, f1), (d0, d1), (i0, i1) = cfg.push_magnitude, cfg.push_duration, cfg.push_interval
    duration = f"{d0:g} s" if d0 == d1 else f"{d0:g}-{d1:g} s"
    return f"{f0:g}-{f1:g} N for {duration} every {i0:g}-{i1:g} s"


def ids_table() -> str:
    """The registered ids: scene, gait, pushes, status."""
    rows = []
    for env_id in [*LATEST_IDS, *(i for i in ENV_IDS if i not in LATEST_IDS)]:
        cfg = _config(env_id)
        scene = "flat ground" if cfg.scene == "flat" else f"{cfg.beam_width:g} m beam"
        status = "latest" if env_id in LATEST_IDS else "as released"
        rows.append((f"[`{env_id}`]({env_id}.md)", scene, _speed(cfg), _pushes(cfg),
                     status))
    return _table(("id", "scene", "gait", "pushes", "status"), rows)


def versions(env_id: str) -> str:
    """The version history of the id's task, this id's version in bold."""
    task, version = _task(env_id), env_id.rsplit("-", 1)[1]
    if version not in dict(VERSIONS.get(task, [])):
        raise ValueError(f"{env_id} has no entry in docs/tables.py's VERSIONS")
    lines = []
    for v, text in VERSIONS[task]:
        name = f"**{task}-{v}**" if v == version else f"{task}-{v}"
        lines.append(f"- {name}: {text}")
    lines.append("- Changes to every id, without a new version: " + "; ".join(ALL_IDS_CHANGES)
                 + ".")
    return "\n".join(lines)


def env_spec(env_id: str) -> str:
    """The generated sections of an id's page."""
    cfg = _config(env_id)
    registered = ", ".join(f"`{k}={v!r}`" for k, v in ENV_IDS[env_id].items())
    return "\n\n".join([
        f"| | |\n|---|---|\n| id | `{env_id}` |\n| registered kwargs | {registered} |\n"
        f"| scene | `{cfg.scene}` |\n| gait | {_speed(cfg)} |\n| pushes | {_pushes(cfg)} |\n"
        f"| action space | `Box(-1, 1, ({cfg.action_size},), float32)` |\n"
        f"| episode | {int(EPISODE_S * CONTROL_HZ)} steps = {EPISODE_S:g} s |\n"
        f"| make | `gym.make(\"{env_id}\")`, `gym.make_vec(\"{env_id}\", num_envs=N)` |",
        "## Action space", action_table(env_id) + "\n\nOther layouts (`action_mode`, "
        "`wrench_axes`, `speed_action`):\n\n" + action_modes_table(),
        "## Observation space", observation_table(env_id),
        "## Reward", reward_table(),
        "## Termination", failure_table(),
        "## Info", "Every `info` has every key on every step; the table is on the "
        "[environments page](index.md#info).",
        "## Arguments", "Every behaviour is a keyword argument of `gym.make` "
        "(and `gym.make_vec`); unknown names and out-of-range values raise a "
        "`ValueError` naming the argument. Defaults as this id registers them:\n\n"
        + arguments_table(env_id),
        "## Version history", versions(env_id),
    ])


def cli_table(prog: str) -> str:
    """Every flag of ``train`` or ``evaluate``: its value, default and help."""
    parser = parsers()[prog]
    rows = []
    for a in flags(parser):
        name = ", ".join(f"`{o}`" for o in a.option_strings)
        if a.nargs == 0:
            value = ""
        elif a.choices:
            value = "{" + ",".join(map(str, a.choices)) + "}"
        else:
            value = a.metavar or a.dest.upper()
            if a.nargs in ("+", "*"):
                value += " ..."
        if a.default is None or a.default is False or a.default == [] \
                or a.default == argparse.SUPPRESS:
            default = ""
        elif isinstance(a.default, list):
            default = f"`{' '.join(map(str, a.default))}`"
        else:
            default = f"`{a.default}`"
        rows.append((name, f"`{value}`" if value else "", default,
                     " ".join((a.help or "").split())))
    return _table(("flag", "value", "default", "meaning"), rows)


def api(package: str) -> str:
    """mkdocstrings blocks (``::: module``) for the package and each of its modules, found on
    disk (subpackages get their own marker), so a new module joins the reference by itself."""
    root = Path(__file__).resolve().parent.parent.joinpath(*package.split("."))
    if not (root / "__init__.py").is_file():
        raise ValueError(f"api: {package!r} is not a package of husky_gym")
    names = [package] + [f"{package}.{p.stem}" for p in sorted(root.glob("*.py"))
                         if p.stem not in ("__init__", "__main__")]
    return "\n\n".join(f"::: {name}" for name in names)


# ------------------------------------------------------------------ rendering

TABLES: dict[str, Callable[..., str]] = {
    "arguments": arguments_table,
    "actions": action_table,
    "action-modes": action_modes_table,
    "observations": observation_table,
    "rewards": reward_table,
    "failures": failure_table,
    "info": info_table,
    "ids": ids_table,
    "versions": versions,
    "env-spec": env_spec,
    "cli": cli_table,
    "api": api,
}


def render(markdown: str) -> str:
    """``markdown`` with every ``<!-- husky-gym: NAME ARGS -->`` line replaced by its table."""

    def table(match: re.Match) -> str:
        name, args = match["name"], match["args"].split()
        if name not in TABLES:
            raise ValueError(f"unknown husky-gym docs marker {name!r}; known: {sorted(TABLES)}")
        return TABLES[name](*args)

    return MARKER.sub(table, markdown)


def markers(markdown: str) -> list[tuple[str, list[str]]]:
    """The (name, args) of every marker in ``markdown``."""
    return [(m["name"], m["args"].split()) for m in MARKER.finditer(markdown)]


__all__ = ["TABLES", "field_docs", "flags", "markers", "parsers", "render", "undocumented"]
