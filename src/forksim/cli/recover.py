"""Salvage a log cut short or damaged (its writer killed, bytes flipped) into a valid, indexed MCAP."""

from __future__ import annotations

from forksim import outputs
from forksim.cli.common import Parser
from forksim.log.recover import recover


def main(argv: list[str]) -> int:
    ap = Parser(prog="forksim recover", description=__doc__)
    ap.add_argument("log", help="the damaged .mcap file")
    ap.add_argument("-o", "--out", required=True, metavar="FILE.mcap", help="where to write the recovered log (never replaced)")
    args = ap.parse_args(argv)
    outputs.output_file(args.out, inputs=[args.log], flag="--out", replace=True,   # recover's own rule: never replaced
                        suffixes=(".mcap",), what="log")
    report = recover(args.log, args.out)  # LogError (exit 1) when nothing could be recovered
    print(report.line(args.log, args.out))
    return 0
