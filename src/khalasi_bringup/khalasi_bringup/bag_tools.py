"""``python -m khalasi_bringup reindex DIR`` and ``info DIR`` (no ROS)."""
from __future__ import annotations

import sys

from .bag import BagError, bag_info, is_finalised, iter_stream, bag_mcap_files, reindex


def main(argv=None, command: str = "info") -> int:
    argv = list(sys.argv if argv is None else argv)
    from pathlib import Path

    from khalasi_msgs_py.cli import CliParser

    ap = CliParser(prog=f"python -m khalasi_bringup {command}")
    ap.add_argument("bag", help="bag directory")
    if command == "reindex":
        ap.add_argument("--drop-original", action="store_true",
                        help="delete the truncated .mcap instead of keeping it as .mcap.truncated")
    args = ap.parse_args(argv[1:])
    if not (Path(args.bag).is_dir() and any(Path(args.bag).glob("*.mcap*"))):
        ap.error(f"argument bag: {args.bag} is not a bag folder (no .mcap file in it)")
    try:
        if command == "reindex":
            if is_finalised(args.bag):
                print(f"{args.bag} is complete; nothing to do")
                return 0
            counts = reindex(args.bag, keep_original=not args.drop_original)
            print(f"reindexed {args.bag}: {sum(counts.values())} messages recovered")
            for t, n in counts.items():
                print(f"  {t}: {n}")
            return 0
        if not is_finalised(args.bag):
            c = iter_stream(bag_mcap_files(args.bag)[0])
            print(f"{args.bag}: NOT finalised; {len(c.messages)} messages in complete chunks "
                  f"({c.stop_reason or 'no footer'}); run `python -m khalasi_bringup reindex {args.bag}`")
            return 1
        info = bag_info(args.bag)
        print(f"bag:      {info.path}\nmessages: {info.message_count}\nduration: {info.duration_ns / 1e9:.3f} s")
        if info.custom_data:
            print("custom:   " + ", ".join(f"{k}={v}" for k, v in info.custom_data.items()))
        w = max((len(t) for t in info.topics), default=0)
        for t, d in info.topics.items():
            print(f"  {t:<{w}}  {d['type']:<36} {d['count']:>7}")
        return 0
    except BagError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
