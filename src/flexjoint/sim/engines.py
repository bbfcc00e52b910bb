"""Every simulation engine, listed in one place.

An engine takes parts (the true plant or arm, disturbances, the reference or the
controller that holds it, the initial state) and :class:`~flexjoint.sim.parts.RunOptions`,
never a scenario, and imports no other engine; its compiled kernel sits in a
``*kernel*`` module of its own. :mod:`flexjoint.sim.dispatch` and
:mod:`flexjoint.sim.arm_dispatch` choose among them for a scenario. The table
names them by string, so reading it loads no compiled code.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Engine:
    """One engine: where it is, what it runs and which kernel it calls.

    Parameters
    ----------
    module, function : str
        ``flexjoint.sim.<module>.<function>``.
    kernel : str
        The compiled module it calls.
    plant : str
        ``"link"`` (the single link (4)-(5)) or ``"arm"`` (n ≥ 1 joints).
    loop : str
        ``"continuous"`` or ``"digital"`` (a controller at Ts on encoder readings).
    batch : bool
        Many plants in one call, threaded across the runs.
    """

    module: str
    function: str
    kernel: str
    plant: str
    loop: str
    batch: bool

    def load(self) -> Callable[..., Any]:
        """The engine function (imports its module and kernel)."""
        return getattr(importlib.import_module(f"flexjoint.sim.{self.module}"), self.function)


ENGINES = (
    Engine("continuous", "run_continuous", "kernel", "link", "continuous", False),
    Engine("batch", "run_batch", "batch_kernel", "link", "continuous", True),
    Engine("sampled", "run_digital", "sampled_kernel", "link", "digital", False),
    Engine("sampled", "run_digital_batch", "sampled_lanes_kernel", "link", "digital", True),
    Engine("arm", "simulate_arm", "arm_kernel", "arm", "continuous", False),
    Engine("arm", "simulate_arm_batch", "arm_kernel", "arm", "continuous", True),
    Engine("arm_sampled", "simulate_arm_sampled", "arm_sampled_kernel", "arm", "digital", False),
    Engine("arm_sampled", "simulate_arm_sampled_batch", "arm_sampled_kernel", "arm", "digital",
           True),
)
"""The engines: every plant × loop × one run or a batch."""

ENGINE_MODULES = tuple(dict.fromkeys(f"flexjoint.sim.{e.module}" for e in ENGINES))
"""Their modules, for the architecture checks (``tools/layers.py``)."""
