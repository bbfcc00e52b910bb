"""Figures and reports: what the commands write for a reader.

``paper`` (the reproduction), ``compare``, ``montecarlo``, ``design``
(``flexjoint analyze``) and ``tuning`` each write a markdown report and
:mod:`.html`'s self-contained ``report.html``; :mod:`.figures` draws a run.
This package imports nothing on its own, so ``SimulationResult.plot`` can
reach :mod:`.figures` without loading the reports.
"""
