"""``flexjoint export``: a scenario's digital controller as dependency-free C99."""

from __future__ import annotations

import dataclasses
import keyword
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

from .._version import __version__
from ..control.arm_digital import ArmDigitalController
from ..control.digital import DigitalController
from ..errors import ParameterError
from ..model.actuator import DCMotor
from ..sim.arm_digital_build import arm_digital_controller
from ..sim.assembly import require_scenario
from ..sim.digital_build import link_digital_controller
from .arm_c_source import arm_controller_model, arm_header, arm_source
from .c_source import header, source
from .drive_source import DRIVE_HEADER, drive_header
from .model import controller_model

if TYPE_CHECKING:
    from ..scenario import Scenario

DEFAULT_SAMPLE_TIME = 1e-3
"""Ts of a continuous scenario exported without ``--sample-time``, s: the 1 kHz loop of
the encoder presets."""
HEADER = "flexjoint_controller.h"
SOURCE = "flexjoint_controller.c"
C_KEYWORDS = frozenset(
    (
        "auto",
        "break",
        "case",
        "char",
        "const",
        "continue",
        "default",
        "do",
        "double",
        "else",
        "enum",
        "extern",
        "float",
        "for",
        "goto",
        "if",
        "inline",
        "int",
        "long",
        "register",
        "restrict",
        "return",
        "short",
        "signed",
        "sizeof",
        "static",
        "struct",
        "switch",
        "typedef",
        "union",
        "unsigned",
        "void",
        "volatile",
        "while",
        "_Bool",
        "_Complex",
        "_Imaginary",
    )
)
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,30}\Z")


def check_prefix(prefix: str) -> str:
    """``prefix`` if it is a C identifier that is not a keyword, else raise naming ``--name``."""
    if not IDENTIFIER.match(prefix) or prefix in C_KEYWORDS or keyword.iskeyword(prefix):
        raise ParameterError(
            f"--name must be a C identifier (letters, digits, _; not starting with a digit; "
            f"at most 31 characters; not a C keyword), got {prefix!r}"
        )
    return prefix


def check_out(out: Path) -> Path:
    """``out`` if it does not exist or is an empty directory, else raise naming ``--out``."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ParameterError(f"--out {str(out)!r} exists and is not an empty directory")
    return out


def export_c(
    scenario: Scenario,
    out: Path,
    sample_time: float | None = None,
    prefix: str = "fj",
) -> list[Path]:
    """Write ``flexjoint_controller.h``, ``.c`` and ``README.md`` into ``out``.

    The controller is ``flexjoint.digital_controller(scenario, sample_time)``,
    written out; ``prefix`` names its C identifiers (``fj_controller``,
    ``fj_reset``, ``fj_step`` by default).

    Raises
    ------
    ParameterError
        For a bad ``--sample-time``, ``--name`` or ``--out``, a controller that
        reads velocities, or a reference without a closed form.
    """
    return export_digital_controller(scenario, out, sample_time, prefix)[0]


def export_digital_controller(
    scenario: Scenario,
    out: Path,
    sample_time: float | None = None,
    prefix: str = "fj",
) -> tuple[list[Path], DigitalController | ArmDigitalController]:
    """:func:`export_c`, also returning the digital controller it wrote out.

    An arm gets ``fj_step(c, q[N], theta[N], tau[N])`` with ``FJ_JOINTS`` in the header
    (:mod:`~flexjoint.export.arm_c_source`).

    A scenario with a ``[controller] sample_time`` exports its own digital loop
    (``sample_time`` overriding Ts). One without gets what
    :func:`~flexjoint.digital_controller` gives at ``sample_time`` (default
    :data:`DEFAULT_SAMPLE_TIME`): the first of zoh, foh and tustin whose sampled loop
    works (``ctrl.settings.discretization`` says which).
    """
    require_scenario(scenario, "export_c")
    check_prefix(prefix)
    check_out(out)
    if sample_time is not None and not (
        isinstance(sample_time, float | int) and 0.0 < sample_time <= 0.1
    ):
        raise ParameterError(f"--sample-time must lie in (0, 0.1] s, got {sample_time!r}")
    if scenario.is_arm:
        return _export_arm(scenario, out, sample_time, prefix)
    if scenario.digital is not None:
        if sample_time is not None:
            digital = dataclasses.replace(scenario.digital, sample_time=float(sample_time))
            scenario = dataclasses.replace(scenario, digital=digital)
        ctrl = link_digital_controller(scenario)
    else:
        Ts = DEFAULT_SAMPLE_TIME if sample_time is None else float(sample_time)
        ctrl = link_digital_controller(scenario, Ts)
        scenario = dataclasses.replace(scenario, digital=ctrl.settings)
    model = controller_model(ctrl)
    out.mkdir(parents=True, exist_ok=True)
    guard = f"{prefix.upper()}_FLEXJOINT_CONTROLLER_H"
    files = {
        HEADER: header(model, prefix, guard),
        SOURCE: source(model, prefix, HEADER),
        "README.md": provenance(scenario, model, prefix),
    }
    files.update(_drive_files(scenario.actuator.motor, ctrl.sample_time, prefix, model.delay))
    return _write(out, files), ctrl


def _drive_files(
    motor: DCMotor | None, sample_time: float, prefix: str, delay: bool, arm: bool = False
) -> dict[str, str]:
    """The DC-motor drive's header and its note, for a scenario with one (else none)."""
    if motor is None:
        return {}
    acting = f"{prefix}_previous" if delay else "tau"
    kept, sets = ("c.held[1][i]", "c.held[1]") if arm else ("c.held_theta", "c.held_theta")
    reset = (f"/* {prefix}_drive_reset(&d[i], theta0[i]) for each joint */" if arm
             else f"{prefix}_drive_reset(&d, theta0);")  # fmt: skip
    drive, each = (
        (f"d[{prefix.upper()}_JOINTS]", f"&d[i], {acting}[i]") if arm else ("d", f"&d, {acting}")
    )
    note = "\n".join([
        "# The DC-motor drive", "",
        f"`{DRIVE_HEADER}` turns the torque that acts into the amplifier's voltage, as the",
        "simulation did (the inverse motor model with the filtered velocity of the motor",
        "readings the controller kept):", "",
        "```c", f'#include "{DRIVE_HEADER}"',
        f"{prefix}_drive {drive};  " + reset,
        f"/* each sample, after {prefix}_step (which sets {sets})"
        + (", for each joint i: */" if arm else ": */"),
        f"double volts = {prefix}_drive_voltage({each}, {kept});",
        "```", "",
        f"With the one-sample computation delay the torque that acts is the previous step's "
        f"(keep it in `{prefix}_previous`, 0 before the first)." if delay
        else "Without a computation delay the torque that acts is this step's.",
        "", f"An arm keeps one `{prefix}_drive` per joint and passes each joint's kept motor "
        "reading.", "",
    ])  # fmt: skip
    return {DRIVE_HEADER: drive_header(motor, sample_time, prefix), "DRIVE.md": note}


def _write(out: Path, files: dict[str, str]) -> list[Path]:
    """Write each ``name: text`` of ``files`` into ``out``; their paths, in order."""
    paths = []
    for name, text in files.items():
        path = out / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def _export_arm(
    scenario: Scenario, out: Path, sample_time: float | None, prefix: str
) -> tuple[list[Path], ArmDigitalController]:
    """The arm's digital controller (its scenario's delay, the first discretisation that
    works) as C99."""
    Ts = sample_time if sample_time is not None else scenario.sample_time
    digital = arm_digital_controller(scenario, float(Ts if Ts is not None else DEFAULT_SAMPLE_TIME),
                                     allow_unworkable=scenario.allow_uncertified)  # a link's too
    model = arm_controller_model(digital)
    out.mkdir(parents=True, exist_ok=True)
    guard = f"{prefix.upper()}_FLEXJOINT_CONTROLLER_H"
    call = (f"double q[{prefix.upper()}_JOINTS], theta[{prefix.upper()}_JOINTS], "
            f"tau[{prefix.upper()}_JOINTS];")  # fmt: skip
    readme = "\n".join([
        f"# {scenario.name}: exported arm controller", "",
        f"Written by flexjoint {__version__} (`flexjoint export`). {scenario.description}", "",
        "```c", f'#include "{HEADER}"', f"{prefix}_controller c;  /* fixed size, no heap */",
        call, f"{prefix}_reset(&c, q, theta);        /* first encoder readings, rad */",
        f"{prefix}_step(&c, q, theta, tau);      /* k-th call at k*Ts: tau in N m */", "```", "",
        "| | |", "|---|---|",
        f"| controller | `{model.name}`, {model.n} joints, {len(model.states)} states |",
        f"| sample time Ts | {model.sample_time!r} s |",
        f"| discretisation | {model.method} |",
        "| one-sample computation delay | " + ("yes |" if model.delay else "no |"),
        f"| torque limit per joint | {_limit(model.torque_limit, 'N·m')} |",
        f"| rate limit per joint | {_limit(model.rate_step / model.sample_time, 'N·m/s')} |",
        "| anti-windup | " + ("applied input |" if model.windup else "none |"),
        f"| references | {', '.join(r.kind for r in model.references)} |",
        f"| certified | {scenario.refusal is None} |", "",
        "Readings that are NaN, ±inf or beyond the measurement bound are replaced by the",
        "last good ones and counted in `held[4][0]` (q) and `held[5][0]` (θ).", "",
    ])  # fmt: skip
    files = {HEADER: arm_header(model, prefix, guard),
             SOURCE: arm_source(model, prefix, HEADER), "README.md": readme}  # fmt: skip
    files.update(_drive_files(scenario.actuator.motor, digital.sample_time, prefix, model.delay,
                              arm=True))
    return _write(out, files), digital


def provenance(scenario: Scenario, model: object, prefix: str) -> str:
    """``README.md``: where the controller came from and how to call it."""
    from .model import ControllerModel

    assert isinstance(model, ControllerModel)
    lines = [
        f"# {scenario.name}: exported controller",
        "",
        f"Written by flexjoint {__version__} (`flexjoint export`). {scenario.description}",
        "",
        "```c",
        f'#include "{HEADER}"',
        f"{prefix}_controller c;                       /* fixed size, no heap */",
        f"{prefix}_reset(&c, q0, theta0);              /* first encoder readings, rad */",
        f"double tau = {prefix}_step(&c, q, theta);    /* k-th call at k*Ts, returns N m */",
        f"{prefix}_set_target(&c, q_target);           /* a new set-point from the next sample */",
        f"tau = {prefix}_step_reference(&c, q, theta, r); /* r: q_d and 4 derivatives */",
        "```",
        "",
        "| | |",
        "|---|---|",
        f"| controller | `{model.name}` ({len(model.states)} states) |",
        f"| sample time Ts | {model.sample_time!r} s |",
        f"| discretisation | {model.method} |",
        "| one-sample computation delay | "
        + ("yes: the command of sample k acts from sample k+1 |" if model.delay else "no |"),
        f"| torque limit | {_limit(model.torque_limit, 'N·m')} |",
        f"| rate limit per sample | {_limit(model.rate_step, 'N·m')} |",
        f"| measurement bound | {model.measurement_bound!r} rad |",
        f"| reference | {model.reference.kind} |",
        f"| measured inputs | {', '.join(model.inputs[: model.m])} |",
    ]
    try:
        certificate = scenario.certificate
    except ParameterError:
        certificate = None
    if certificate is not None:
        lines.append(f"| certified | {certificate.certified} |")
        for key, value in certificate.as_dict().items():
            if isinstance(value, float):
                lines.append(f"| {key} | {value:.6g} |")
    lines += [
        "",
        "Readings that are NaN, ±inf or beyond the measurement bound are replaced by the",
        "last good ones (a non-finite first reading given to `reset` starts from 0 rad);",
        "the command is finite and within the limits. The state is in the",
        f"struct: `xi` (labels in `{SOURCE}`), held readings, last command and the counts",
        "`bad_q`, `bad_theta`, `limited`, `faults`.",
        "",
    ]
    return "\n".join(lines)


def _limit(value: float, unit: str) -> str:
    return "none" if math.isinf(value) else f"{value!r} {unit}"
