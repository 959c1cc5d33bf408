"""Print or export a damper parameter set as TOML (loads back to the identical set)."""

from __future__ import annotations

import pathlib
import sys

from forksim import outputs
from forksim.cli.common import Parser, only_with, resolving
from forksim.damper.params import dump_params, get_params_set


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim params", description=__doc__.splitlines()[0])
    ap.add_argument("--set", default="paper",
                    help="paper, bike, paper-onset, bike-onset, or a params TOML path (default paper)")
    ap.add_argument("--out", metavar="FILE.toml", help="write the TOML here instead of printing it")
    outputs.add_overwrite_flag(ap)
    a = ap.parse_args(argv)
    only_with(a, "--out", {"--overwrite": False})     # printed, the TOML replaces nothing
    with resolving("--set"):
        if pathlib.Path(a.set).is_file():
            from forksim.fork.registry import check_params_kind

            check_params_kind("auto", a.set, advice="forksim params exports the auto-tuning damper's sets: give "
                                                    "one of its sets or a params file of its keys", flag="--set")
        text = dump_params(get_params_set(a.set))
    if a.out:
        source = a.set if pathlib.Path(a.set).is_file() else None
        p = outputs.output_file(a.out, inputs=[source], flag="--out", replace=a.overwrite,
                                suffixes=(".toml",), what="params file")   # what --params and --set read
        outputs.write_text(p, text)
        print(f"wrote {p}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
