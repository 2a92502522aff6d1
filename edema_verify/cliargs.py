"""Argument helpers shared by the CLI's verbs: scene selection, ``--set``, number lists."""
from __future__ import annotations

import math

from .errors import ValidationError

__all__ = ["floats", "parse_settings", "add_scene_arguments", "scene_from_args"]


def floats(text, name):
    """A comma-separated list of finite numbers."""
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ValidationError(f"{name} must be a comma-separated list of numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ValidationError(f"{name} must hold finite numbers, got {text!r}")
    return vals


def parse_settings(items) -> dict:
    settings = {}
    for item in items or []:
        if "=" not in item:
            raise ValidationError(f"--set takes KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        settings[k.strip()] = v.strip()
    return settings


def add_scene_arguments(p, default=None, required=False):
    """--scene NAME | --scene-file FILE, --set KEY=VALUE (repeatable)."""
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--scene", default=None, help=f"named scene: fig3, fig5, table2{f' (default {default})' if default else ''}")
    g.add_argument("--scene-file", help="TOML scene file ([si] or [dimensionless] table)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene key (repeatable)")
    p.set_defaults(_default_scene=default)


def scene_from_args(args):
    """The :class:`~edema_verify.scenefile.SceneSpec` the arguments name."""
    from .scenefile import resolve_scene
    name = args.scene if (args.scene or args.scene_file) else args._default_scene
    return resolve_scene(name, args.scene_file, parse_settings(args.set))
