"""The dissertation's experiments, one module per chapter, behind ``obsrs reproduce``.

Each chapter module (``ch2_gramians``, ``ch8_epidemic``, ``ch8_goodwin``; later ``ch3_...``,
``ch4_5_...``, ``ch6_...``, ``ch7_...``) defines

- ``CHAPTER``, the chapter's title in the report, and
- ``EXPERIMENTS``, ``{name: run}`` with ``run(out_dir, **choices) -> list[Claim]``: it writes
  its figures into ``out_dir`` and returns what it measured as :class:`Claim` objects.

A chapter module only consumes the library (:mod:`obsrs`, :mod:`obsrs.network`,
:mod:`obsrs.plotting`); importing it has no side effects. Adding a chapter is adding its module
name to :data:`CHAPTERS`. :func:`experiments` is the registry, :func:`run` the runner of
``obsrs reproduce`` and :func:`write_report` the report writer.

Examples
--------
>>> from obsrs import experiments
>>> table = experiments.experiments()
>>> table["fig-8-1-sis"][0]
'Chapters 6 and 8: sensor placement in networks'
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

from obsrs.experiments.claims import Claim, print_claims
from obsrs.experiments.report import ExperimentResult, write_report
from obsrs.experiments.runner import run, run_experiment

__all__ = [
    "CHAPTERS",
    "Claim",
    "ExperimentResult",
    "experiments",
    "print_claims",
    "run",
    "run_experiment",
    "write_report",
]

#: The chapter modules of :mod:`obsrs.experiments`, in report order.
CHAPTERS = (
    "ch2_gramians",
    "ch3_active_sensing",
    "ch4_5_feedback",
    "ch6_privacy",
    "ch7_robot",
    "ch8_epidemic",
    "ch8_goodwin",
)

Experiment = Callable[[Path], list[Claim]]


def experiments() -> dict[str, tuple[str, Experiment]]:
    """Return the registry: every experiment's name, chapter and function, in report order.

    Returns
    -------
    dict
        ``{name: (chapter title, run)}``, chapter by chapter in :data:`CHAPTERS` order.

    Raises
    ------
    ValueError
        Two chapters registering the same experiment name.

    Examples
    --------
    >>> from obsrs.experiments import experiments
    >>> list(experiments())[:3]
    ['gramian-linear', 'example-2-18', 'estimation-2-25']
    """
    table: dict[str, tuple[str, Experiment]] = {}
    for module_name in CHAPTERS:
        module = importlib.import_module(f"obsrs.experiments.{module_name}")
        for name, fn in module.EXPERIMENTS.items():
            if name in table:
                raise ValueError(f"experiment {name!r} is registered twice ({module_name})")
            table[name] = (module.CHAPTER, fn)
    return table
