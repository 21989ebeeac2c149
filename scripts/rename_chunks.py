"""Give a controller's stored benchmark chunks another name: what shipping a policy under a new name needs.

    python scripts/rename_chunks.py STORE/chunks.jsonl OUT/chunks.jsonl [OLD=NEW ...] [--keep SPEC ...]
                                    [--episodes N]

OLD is a controller spec, or ``spec@SHA16`` as the store has it for a file that has changed since (the shipped
name before a swap: ``khalasi@d201c23ac4516301=khalasi_wakes``).
A chunk's key names its controller with the SHA-256 of the policy file (``khalasi_policy.chunk_store``), so a
policy file copied under another name (``policies/khalasi.pt`` from a candidate's file, the old one to
``policies/khalasi_wakes.pt``) has the same episodes under the new name: each OLD controller spec's chunks are
written with NEW in their key and records, provided NEW's file has the same bytes as OLD's (else the episodes
would not be NEW's and the script stops).  Other chunks are copied as they are; the input is left alone.
``--keep`` writes only the chunks of those controller specs (after renaming), ``--episodes N`` only those of
episodes below N, and a chunk stored twice is written once: what a committed store needs, no more.
``--current`` also drops a kept policy's chunks flown with another version of its file (a SHA other than the
file's now: the shipped name's episodes from before a swap).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from khalasi_policy.chunk_store import controller_fingerprint


def rename(lines, mapping: dict[str, str], keep=None, episodes=None, current: bool = False
           ) -> tuple[list[str], dict[str, int]]:
    """The rewritten lines and the count of chunks renamed per OLD (``keep``, ``episodes``, ``current``: the module
    docstring)."""
    fp = {}
    for old, new in mapping.items():
        # OLD as stored: "spec@sha16" names a file that has since changed (the shipped name before a swap)
        f_old = old if "@" in old else controller_fingerprint(old)
        f_new = controller_fingerprint(new)
        if "@" not in f_old or f_old.split("@")[-1] != f_new.split("@")[-1]:
            raise ValueError(f"{new!r} is not the same policy file as {old!r} ({f_old} vs {f_new})")
        fp[f_old] = (old, new, f_new)
    now = {spec: controller_fingerprint(spec) for spec in (keep or ())} if current else {}
    out, seen, counts = [], set(), {old: 0 for old in mapping}
    for line in lines:
        try:
            row = json.loads(line)
            key = json.loads(row["key"])
        except (ValueError, KeyError, TypeError):
            continue                              # a cut line: the store ignores it too
        hit = fp.get(key["controller"])
        if hit is not None:
            old, new, f_new = hit
            key["controller"] = f_new
            row["key"] = json.dumps(key, sort_keys=True, default=float)
            for r in row["records"]:
                r["controller"] = new          # the records name the spec the run was given
            counts[old] += 1
        name = key["controller"].split("@")[0]
        if keep is not None and name not in keep:
            continue
        if "@" in now.get(name, "") and key["controller"] != now[name]:
            continue                              # another version of the file than the one under the name now
        if episodes is not None and key["first"] + key["n"] > episodes:
            continue
        if row["key"] in seen:
            continue
        seen.add(row["key"])
        out.append(json.dumps(row))
    return out, counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("store", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("pairs", nargs="*", help="OLD=NEW controller specs (shipped names or policy paths)")
    ap.add_argument("--keep", nargs="+", help="write only these controllers' chunks (specs after renaming)")
    ap.add_argument("--episodes", type=int, help="write only the chunks of episodes below this")
    ap.add_argument("--current", action="store_true",
                    help="with --keep: drop a policy's chunks flown with another version of its file")
    a = ap.parse_args(argv)
    try:
        mapping = dict(p.split("=", 1) for p in a.pairs)
        lines, counts = rename(a.store.read_text().splitlines(), mapping, a.keep and set(a.keep), a.episodes,
                               a.current)
    except (ValueError, OSError) as e:
        print(f"rename_chunks: {e}", file=sys.stderr)
        return 2
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("".join(line + "\n" for line in lines))
    print(f"wrote {a.out}: {len(lines)} chunks; " + ", ".join(f"{n} chunks {o} -> {mapping[o]}"
                                                          for o, n in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
