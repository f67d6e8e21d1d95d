"""The ``firewarp`` command line, the only package that holds click code.

Each command lives in its own module and is imported only when used (or listed by --help), so that
a problem in one of them never breaks the others (``LAZY_COMMANDS``).
"""

from __future__ import annotations

import click

from .options import fail, plain_warnings, read_results

# ---------------------------------------------------------------------------------------- commands
# Commands defined in other modules, imported only when used (or listed by --help), so that a
# problem in one of them never breaks the others: name -> "module:attribute".
LAZY_COMMANDS = {
    "plan": "firewarp.cli.plan:plan",
    "validate": "firewarp.cli.plan:validate",
    "generate": "firewarp.cli.datasets:generate",
    "solve": "firewarp.cli.datasets:solve",
    "mine": "firewarp.cli.fire:mine",
    "train": "firewarp.cli.fire:train",
    "train-mpnet": "firewarp.cli.fire:train_mpnet",
    "db": "firewarp.cli.fire:db",
    "bench": "firewarp.cli.bench:bench",
    "show": "firewarp.cli.show:show",
}


class LazyGroup(click.Group):
    """A click group whose commands may live in other modules (see ``LAZY_COMMANDS``)."""

    def __init__(self, *args, lazy_commands: dict[str, str] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy_commands = dict(lazy_commands or {})

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(self.lazy_commands))

    def get_command(self, ctx: click.Context, name: str):
        command = super().get_command(ctx, name)
        if command is not None or name not in self.lazy_commands:
            return command
        module_name, attr = self.lazy_commands[name].split(":")
        try:
            import importlib

            command = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as exc:
            return _unavailable_command(name, f"{self.lazy_commands[name]}: {exc}")
        if not isinstance(command, click.Command):
            return _unavailable_command(name, f"{self.lazy_commands[name]} is not a click command")
        return command


def _unavailable_command(name: str, why: str) -> click.Command:
    def run():
        raise fail(f"command {name!r} is unavailable ({why})")

    return click.Command(name, callback=run, help=f"(unavailable: {why})",
                         context_settings={"ignore_unknown_options": True, "allow_extra_args": True})


@click.group(cls=LazyGroup, lazy_commands=LAZY_COMMANDS,
             context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 110})
@click.version_option(package_name="firewarp")
@click.pass_context
def main(ctx: click.Context) -> None:
    """FIRE experience-based motion planning for the Fetch robot."""
    from ..device import compile_notice

    ctx.with_resource(plain_warnings())
    ctx.with_resource(compile_notice(lambda: click.echo("compiling kernels (first run only)...", err=True)))




__all__ = ["LAZY_COMMANDS", "main", "read_results"]
