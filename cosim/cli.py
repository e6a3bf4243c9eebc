"""The `cosim` command line. Each subcommand lives in its own module, which provides
`configure(parser)` (add the arguments) and `run(args) -> int` (do the work)."""
from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module, one-line help)
SUBCOMMANDS = {
    "build": ("cosim.fmu", "build fmus/ThrowController.fmu from controller_fmu_src/"),
    "throw": ("cosim.experiment", "co-simulate one throw and write its trace"),
    "experiment": ("cosim.experiment", "run the paper experiment: 10 nominal + 10 proposed throws, Table 1, Fig. 9"),
    "plan": ("cosim.design", "trajectory design maps (Figs. 4-7) and the release point for a mark"),
}


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        getattr(module, f"configure_{name}")(p)
        p.set_defaults(_run=getattr(module, f"run_{name}"))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
