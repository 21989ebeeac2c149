"""Write a policy file that flies a residual policy behind a progress shield.

    python scripts/shield_policy.py khalasi runs/khalasi_shielded.pt --speed 0.3 --floor 0

Where the boat's velocity made good toward the goal (surge plus measured flow, from its own observation)
is below ``--speed`` m/s, neither thruster may run more than ``-floor`` below the go-to-goal prior's duty
(``--gain`` k: k duty units higher per m/s short of the speed; ``--deadline`` f: the speed rises to the
distance left over f times the time left, ``SACConfig.shield_deadline``, for a policy that observes it);
elsewhere the policy acts as trained
(``SACConfig.shield_speed``, ``policy.with_shield``).  For a policy that observes the chart:
``--clearance`` (m) lets the shield go within that distance of a dry cell, ``--avoid`` (m) makes the prior
steer around charted land within that distance (``SACConfig.prior_avoid``) and ``--near-land`` (m) holds
the floor within that distance of land whatever the speed (``SACConfig.shield_near_land``), ``--onshore``
(m) within that distance of land the boat is being set onto (``SACConfig.shield_onshore``; ``--onshore-full``: there
the prior at full duty instead of the policy, ``SACConfig.shield_onshore_full``); ``--governor``
(m/s) caps the thrust at the prior's above that speed made good (``SACConfig.governor_speed``); ``--crab``
(m/s) makes the prior hold the goal bearing over ground in the measured current (``SACConfig.prior_crab``;
``--crab-not-upstream``: only where the current does not oppose the goal direction);
``--pace`` f paces a weak current behind (``SACConfig.shield_pace``: below ``--pace-current`` m/s, the shield
speed at least the pace that arrives in f of the time left, and ahead of it steering only; ``--pace-clearance``
(m): the steering only that far from land; ``--pace-route``: the pace's distance is the chart route's remaining
length, not the next waypoint's, ``SACConfig.shield_pace_route``, for a routed policy); ``--route`` (m) makes the
policy steer at a route around charted land that keeps that clearance, its waypoint up to ``--lookahead`` m ahead
(``ObservationConfig.route_clearance``, ``policy.with_route``);
``--no-shield`` leaves the shield out (``khalasi --no-shield --route 8``: the shipped policy, routed).  The networks
are the input file's; the output loads with ``load_policy(path)`` wherever a policy does.
"""
from __future__ import annotations

import argparse
import sys

from khalasi_policy.policy import (PolicyLoadError, load_policy, save_policy, with_ahead_only, with_governor,
                                   with_pace, with_prior_avoid, with_prior_crab, with_route, with_shield)


#: the optional settings (m, m/s or per m/s; 0 = off): flag -> (help, what the summary line says when set)
SETTINGS = {
    "--clearance": ("m: no push within this distance of a dry chart cell (0: chart-blind; needs a chart policy)",
                    ", clearance {} m"),
    "--gain": ("per m/s: the floor rises by this much for each m/s made good short of --speed",
               ", rising {} per m/s short"),
    "--deadline": ("fraction in (0, 1]: the shield speed rises to the distance left / (this x the time left)",
                   ", deadline-aware at {} of the time left"),
    "--avoid": ("m: the prior steers around a dry chart cell within this distance (needs a chart policy)",
                ", prior steering around land within {} m"),
    "--near-land": ("m: the floor also holds within this distance of a dry chart cell (needs a chart policy)",
                    ", floor held within {} m of land"),
    "--onshore": ("m: the floor also holds within this distance of dry chart cells the boat moves toward",
                  ", floor held within {} m of land the boat is set onto"),
    "--governor": ("m/s: above this speed made good no thruster runs above the prior's duty",
                   ", governed above {} m/s made good"),
    "--governor-clearance": ("m: the governor acts only with no dry chart cell this near (needs a chart policy)",
                             " beyond {} m of land"),
    "--upstream-speed": ("m/s: the shield speed where the current opposes the goal direction",
                         ", at least {} m/s against the current"),
    "--upstream-clearance": ("m: the upstream speed holds only with no dry chart cell this near (needs a chart policy)",
                             " beyond {} m of land"),
    "--ahead-only": ("m: no astern thrust beyond this distance of every dry chart cell (needs a chart policy)",
                     ", no astern beyond {} m of land"),
    "--crab": ("m/s: the prior holds the goal bearing over ground in the measured current, at a water speed of at "
               "least this", ", prior crabbing at {} m/s or more"),
    "--route": ("m: steer at a chart route that keeps this clearance where land blocks the goal (any policy)",
                ", routed around land at {} m"),
    "--pace": ("fraction in (0, 1]: in a weak current behind, the pace that arrives in this x the time left, and "
               "ahead of it steer only", ", pacing a weak current behind at {} of the time left"),
    "--pace-clearance": ("m: the pace's steer-only holds only with no dry chart cell this near (needs a chart policy)",
                         " beyond {} m of land"),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy", help="shipped name or policy file")
    ap.add_argument("out", help="the shielded policy file to write")
    ap.add_argument("--speed", type=float, default=0.3, help="made-good speed (m/s) below which the floor applies")
    ap.add_argument("--floor", type=float, default=0.0, help="how far below the prior's duty a thruster may go")
    for flag, (text, _) in SETTINGS.items():
        ap.add_argument(flag, type=float, default=0.0, help=text)
    ap.add_argument("--lookahead", type=float, default=30.0, help="m: how far along the route its waypoint lies")
    ap.add_argument("--pace-current", type=float, default=0.3,
                    help="m/s: the --pace holds where the measured current is weaker than this (default 0.3)")
    ap.add_argument("--pace-route", action="store_true",
                    help="the --pace measures the chart route's remaining length, not the distance to its next "
                         "waypoint (a routed policy: the input's route or --route)")
    ap.add_argument("--deadline-upstream", action="store_true",
                    help="the --deadline schedule only where the current opposes the goal direction")
    ap.add_argument("--onshore-full", action="store_true",
                    help="within --onshore, where set onto land, the prior at full duty instead of the policy")
    ap.add_argument("--crab-not-upstream", action="store_true",
                    help="the --crab only where the current has no component against the goal direction")
    ap.add_argument("--no-shield", action="store_true",
                    help="no progress shield (any policy, e.g. the shipped one with only --route)")
    args = ap.parse_args(argv)
    try:
        shielded = load_policy(args.policy)
        if not args.no_shield:
            shielded = with_shield(shielded, args.speed, args.floor, args.clearance, args.gain, args.near_land,
                                   args.onshore, args.deadline, args.deadline_upstream, args.upstream_speed,
                                   args.upstream_clearance, args.onshore_full)
        if args.avoid:
            shielded = with_prior_avoid(shielded, args.avoid)
        if args.governor or args.governor_clearance:
            shielded = with_governor(shielded, args.governor, args.governor_clearance)
        if args.crab:
            shielded = with_prior_crab(shielded, args.crab, upstream=not args.crab_not_upstream)
        if args.ahead_only:
            shielded = with_ahead_only(shielded, args.ahead_only)
        if args.route:          # before the pace, which may read the route's length
            shielded = with_route(shielded, args.route, args.lookahead)
        if args.pace or args.pace_clearance or args.pace_route:
            shielded = with_pace(shielded, args.pace, args.pace_current, args.pace_clearance, args.pace_route)
    except (PolicyLoadError, ValueError) as e:
        print(f"shield_policy: {e}", file=sys.stderr)
        return 2
    save_policy(shielded, args.out)
    values = [(getattr(args, flag[2:].replace("-", "_")), said) for flag, (_, said) in SETTINGS.items()]
    print(f"wrote {args.out}: {args.policy}"
          + (" unshielded" if args.no_shield else f" behind a shield at {args.speed} m/s, floor {args.floor}")
          + "".join(said.format(value) for value, said in values if value)
          + (f" ({args.lookahead} m ahead)" if args.route else "")
          + (" (the deadline against the current only)" if args.deadline_upstream else "")
          + (" (full way on where set onto land)" if args.onshore_full else "")
          + (" (the crab off upstream)" if args.crab and args.crab_not_upstream else "")
          + (f" (in currents below {args.pace_current} m/s)" if args.pace else "")
          + (" (on the route's remaining length)" if args.pace_route else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
