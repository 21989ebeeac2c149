"""The paper's tables and figures reproduced on our code: ``make paper`` (or ``make paper-quick``).

    .venv/bin/python scripts/paper.py [--quick] [--out results] [--workers 2] [--no-oracle]
                                      [--khalasi khalasi] [--naive naive] [--allow-standin]

``scripts/paper.py`` is the command line of :func:`khalasi_policy.report.run.main`.

Writes ``<out>/paper.md`` (every table, the figures, timings and provenance),
``<out>/paper_records.json`` (every episode record, without trajectories)
and the PNGs:

* **Table I**: Khalasi's success per cylinder flow (oscillating, single,
  double) x spawn layout (vertical, L-shaped, 10 x 10 grid).
* **Table II**: thrust impulse (N s, mean +- std over successful episodes, the
  first ``energy`` vertical-layout episodes of each flow, the same episodes for
  every controller) for Khalasi, A* and naive RL, the oracle's lower bound and
  its rollout, and the efficiencies computed the paper's way:
  ``(baseline - khalasi) / baseline`` per baseline and their mean.
* **Oracle convergence**: the refinement table of the first vertical episode of
  each flow (``converge_oracle``), its cost reported separately.
* **Fig. 5** ``fig5_trajectories.png``: sample trajectories over the flow speed
  at the episode's start, coloured by the thrust impulse of each step.
* **Fig. 6** ``fig6_grid.png``: 10 x 10 spawn grid, target (290, 50), 5 flow
  initialisations per point: success rate and mean energy per point.
* **Generalisation** ``fig7_generalisation.png``: double gyre, quad gyre and the
  real-ocean samples in ``../shared/data/ocean`` (``$KHALASI_OCEAN_DATA``;
  rescaled to 300 m / 0.8 m/s peak, 2x refined as the paper), random layout
  (start and goal >= 50 m apart): success and sample trajectories (green
  reached, red failed).  A missing file or a flow that fails to load is skipped
  with its reason in the markdown.

``--oracle-only`` runs just the oracle's part into ``<out>/oracle.md`` (and
``oracle_records.json``), next to the controllers' energies on the same
episodes read from an existing ``<out>/paper_records.json`` (e.g. after a
``--no-oracle`` run); ``--reuse-oracle`` re-renders it from a saved
``oracle_records.json`` of the same scale and seed (the oracle does not depend
on the controllers).  ``--quick`` runs a few episodes of everything (a CI smoke test of the
pipeline, minutes); the full scale targets <= 30 min on the 2-core machine
without the oracle (``--no-oracle``).  Policies: ``--khalasi``/``--naive``
take a shipped name or a policy path; ``--allow-standin`` substitutes the
go-to-goal controller for a policy that cannot be loaded (labelled as such
everywhere), for pipeline tests before policies ship.

Modules, one concern each: :mod:`.settings` (the scales, flows, layouts and
the paper's own figures), :mod:`.run` (orchestration: which episodes run,
through which evaluation call), :mod:`.stats` (statistics of the records),
:mod:`.figures` (the PNGs) and :mod:`.markdown` (``paper.md``, ``oracle.md``).
"""
from __future__ import annotations
