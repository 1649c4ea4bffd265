"""The `drake-grasp` subcommands, one module each (drake_grasp/cli.py lists them).

Each module's `register(subparsers)` adds its parser(s) with `command_parser`, which sets the
function the CLI calls with the parsed arguments; the options several commands share are defined
once, in options.py (those only a pair of commands shares, in option_groups.py).
"""

import inspect


def command_parser(subparsers, name: str, *, summary: str, description: str | None = None, run=None):
    """A subcommand's parser: `summary` is its line in the parent's help, `description` its help
    page (default: the docstring of `run`, else the summary), `run(args)` what it does (its return
    value is the exit status). A docstring written for the help page documents the function too."""
    if description is None and run is not None and run.__doc__:
        description = inspect.cleandoc(run.__doc__)
    parser = subparsers.add_parser(name, help=summary, description=description or summary)
    if run is not None:
        parser.set_defaults(func=run)
    return parser
