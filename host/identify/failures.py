"""How an identification experiment ends on a legitimate but hard plant (issue 23, S21).

A plant inside the parameter table's ranges may still be one an experiment
cannot drive or a fit cannot resolve (a stiffness of 10^7 N m/rad, a Stribeck
velocity of 10^-6 rad/s, 100 counts of resolver noise).  Each way ends in one
line saying what failed and what to do, with its own exit status:

  - the experiment stopped for safety (the arm driven past the firmware's
    limits, a plant state no longer finite): :class:`ExperimentStopped`,
    exit 3 as `rpl run`'s safety stop; what was saved is kept, nothing is
    identified;
  - a fit the data cannot make (a singular least-squares problem, an
    estimate that is not finite): :class:`FitImpossible`, exit 1 (the
    experiment ran; its answer is that this parameter cannot be had from
    it); nothing is written.
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np

from nsklab.firmware import InputError
from nsklab.firmware._common import NSKLabError
from nsklab.host.core.executive import RunStopped

EXIT_FIT_IMPOSSIBLE = 1
EXIT_STOPPED = 3  # as rpl run's EXIT_SAFETY


class IdentificationFailed(NSKLabError):
    """An identification that cannot be completed on this plant; `exit_status` is rpl's."""

    exit_status = EXIT_FIT_IMPOSSIBLE

    def advised(self, advice: str) -> IdentificationFailed:
        """The same failure, with what to do appended."""
        return type(self)(f"{self}; {advice}")


class ExperimentStopped(IdentificationFailed):
    exit_status = EXIT_STOPPED


class FitImpossible(IdentificationFailed):
    exit_status = EXIT_FIT_IMPOSSIBLE


@contextmanager
def step(what: str, names: str):
    """Run one experiment and its fit (`what`, giving parameters `names`): a safety stop or a fit that
    cannot be made leaves it as one of the failures above; a person's mistake stays an InputError."""
    try:
        yield
    except (InputError, IdentificationFailed):
        raise
    except RunStopped as exc:
        raise ExperimentStopped(f"{what}: the experiment stopped for safety at {exc}: nothing identified") from exc
    except np.linalg.LinAlgError as exc:
        raise FitImpossible(f"{what}: {names} cannot be fitted: the data give a singular least-squares problem "
                            f"({exc})") from exc  # fmt: skip


def check_finite(what: str, estimates: dict, intervals: bool = True) -> None:
    """Every estimate's value (and with `intervals` its 95 % half-width) a finite number, else
    FitImpossible naming the parameters.  (oneshot flags an unbounded interval as poorly identifiable.)"""
    bad = [name for name, e in estimates.items()
           if not (math.isfinite(float(e.value)) and (math.isfinite(float(e.ci95)) or not intervals))]  # fmt: skip
    if bad:
        values = ", ".join(f"{name} = {float(estimates[name].value):g} +- {float(estimates[name].ci95):g}"
                           for name in bad)  # fmt: skip
        raise FitImpossible(f"{what}: {', '.join(bad)} cannot be fitted: the fit gives {values}")


def advice(true_given: bool, noise: float) -> str:
    """What a person can do about a failure, from what was asked."""
    if noise:
        return f"lower --noise (now {noise:g} counts): the fit cannot resolve the friction through that much noise"
    if true_given:
        return "check --true's values against Section 5.4's (rpl run --plant-friction FILE shows the arm with them)"
    return "the experiment cannot identify this plant"
