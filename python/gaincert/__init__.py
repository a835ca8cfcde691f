"""gaincert from Python: certify the stability of robot compliant-motion gains.

A thin layer over the gaincert Rust library (Kazerouni & Kim, *Stability of the Robot
Compliant Motion Control, Part II*): every number comes from the same code as the
``gaincert`` command line, numpy arrays in and out, no temporary files.

>>> import gaincert
>>> study = gaincert.Study.load("specs/umn/study.json")
>>> cert = study.certify()
>>> cert.proposed_certified, cert.max_certified_h0_m_per_n  # doctest: +SKIP

Bad input raises :class:`InputError` (``file``, ``field``, ``line``, ``column``,
``message``); other failures raise :class:`GaincertError`.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from . import _gaincert
from ._gaincert import GaincertError, InputError, Robot, __version__, sensitivity

__all__ = [
    "Certificate",
    "CommandResult",
    "GaincertError",
    "InputError",
    "Robot",
    "Simulation",
    "Study",
    "__version__",
    "audit",
    "check",
    "optimize",
    "sensitivity",
]

PathLike = Union[str, "os.PathLike[str]"]


class Certificate:
    """A certificate as ``gaincert certify`` writes it (``certificate.json``).

    The main results are typed attributes; :meth:`to_dict` is the whole document, equal to
    the command line's JSON.
    """

    def __init__(self, document: Dict[str, Any], passed: bool) -> None:
        self._doc = document
        self._passed = passed

    @property
    def passed(self) -> bool:
        """Whether ``certify`` would exit 0: the proposed H0 is certified under the criterion
        (and, when validated, the simulation agrees)."""
        return self._passed

    @property
    def criterion(self) -> str:
        """The condition that decided the verdict: ``sampled``, ``eq19`` or ``both``."""
        return self._doc["verdict"]["criterion"]

    @property
    def proposed_certified(self) -> bool:
        """Whether the proposed H0 is certified under the criterion."""
        return self._doc["verdict"]["proposed_certified"]

    @property
    def eq19_certified(self) -> bool:
        """Whether the proposed H0 satisfies eq. (19), H0 < inf σmin(S)."""
        return self._doc["verdict"]["eq19_certified"]

    @property
    def sampled_certified(self) -> Optional[bool]:
        """Whether the sampled-data certificate holds at the proposed H0 (None when not
        computed)."""
        return self._doc["verdict"].get("sampled_certified")

    @property
    def message(self) -> str:
        """The verdict in words, as ``certify`` prints it."""
        return self._doc["verdict"]["message"]

    @property
    def proposed_h0_m_per_n(self) -> float:
        """The proposed compensator gain H0 (m/N)."""
        return self._doc["h0"]["proposed"]

    @property
    def max_certified_h0_m_per_n(self) -> float:
        """The largest H0 eq. (19) certifies: the guaranteed lower bound of inf σmin(S) (m/N)."""
        return self._doc["h0"]["max_certified"]

    @property
    def max_sampled_certified_h0_m_per_n(self) -> Optional[float]:
        """The largest H0 the sampled-data certificate holds for (m/N), or None."""
        sampled = self._doc.get("sampled") or {}
        return (sampled.get("max_certified") or {}).get("certified_h0_m_per_n")

    @property
    def inf_sigma_min_s_m_per_n(self) -> float:
        """The smallest sampled σmin(S) along the trajectory (m/N)."""
        return self._doc["sensitivity"]["inf_sigma_min_s"]

    @property
    def inf_sigma_min_s_lower_bound_m_per_n(self) -> float:
        """The guaranteed lower bound of σmin(S) between the samples too (m/N)."""
        return self._doc["sensitivity"]["inf_sigma_min_s_lower_bound"]

    @property
    def sup_sigma_max_s_m_per_n(self) -> float:
        """The largest sampled σmax(S) along the trajectory (m/N)."""
        return self._doc["sensitivity"]["sup_sigma_max_s"]

    @property
    def singular_margin_rad(self) -> float:
        """The guaranteed joint-space distance from the trajectory to a singularity (rad)."""
        return self._doc["singularity"]["margin_rad"]

    @property
    def inputs_sha256(self) -> str:
        """SHA-256 over every input file the study read."""
        return self._doc["inputs_sha256"]

    @property
    def tool_version(self) -> str:
        """The gaincert version that computed the certificate."""
        return self._doc["tool_version"]

    @property
    def sampled(self) -> Optional[Dict[str, Any]]:
        """The sampled-data section (None for studies without ``environment`` and
        ``simulation``)."""
        return self._doc.get("sampled")

    @property
    def validation(self) -> Optional[Dict[str, Any]]:
        """The closed-loop validation section (``certify(validate=True)``), or None."""
        return self._doc.get("validation")

    def to_dict(self) -> Dict[str, Any]:
        """The whole certificate, as ``gaincert certify --json`` prints it."""
        return json.loads(json.dumps(self._doc))

    def to_json(self) -> str:
        """The certificate as JSON text."""
        return json.dumps(self._doc)

    def __repr__(self) -> str:
        verdict = "certified" if self.proposed_certified else "NOT certified"
        return (
            f"<Certificate {self.criterion}: H0 = {self.proposed_h0_m_per_n:g} m/N {verdict}; "
            f"eq. (19) up to {self.max_certified_h0_m_per_n:.6g} m/N>"
        )


class Simulation:
    """One closed-loop run: its summary (``summary.json``) and time series (numpy arrays)."""

    def __init__(self, summary: Dict[str, Any], series: Dict[str, np.ndarray]) -> None:
        self.summary = summary
        """The run's summary, as ``gaincert simulate --json`` prints it for one H0."""
        self.series = series
        """The recorded samples: ``t_s`` (N,), ``q``, ``qd``, ``q_desired``, ``tau`` (N, n),
        ``tip_world_m`` (N, 3), ``delta_x_task_m`` (N, m), ``normal_force_n``,
        ``tangential_force_n``, ``normal_force_max_n``, ``contact_losses``,
        ``commanded_penetration_m`` (N,)."""

    @property
    def verdict(self) -> str:
        """``stable``, ``unstable`` or ``inconclusive``."""
        return self.summary["verdict"]

    @property
    def h0_m_per_n(self) -> float:
        """The compensator gain of the run (m/N)."""
        return self.summary["h0_m_per_n"]

    def __repr__(self) -> str:
        return f"<Simulation H0 = {self.h0_m_per_n:g} m/N: {self.verdict}, {len(self.series['t_s'])} samples>"


class CommandResult:
    """What ``check``, ``optimize`` or ``audit`` gave: the JSON document the command line's
    ``--json`` (``check``: ``--format json``) prints, and whether it passed (exit 0)."""

    def __init__(self, document: Dict[str, Any], passed: bool) -> None:
        self.document = document
        """The command's JSON document."""
        self.passed = passed
        """Whether the command would exit 0."""

    def to_dict(self) -> Dict[str, Any]:
        """The document."""
        return self.document

    def __repr__(self) -> str:
        return f"<CommandResult passed={self.passed}>"


class Study:
    """A study file (robot, gains, trajectory, compensator, and optionally the environment
    and simulation of the loop as implemented), loaded and validated."""

    def __init__(self, inner: "_gaincert.Study") -> None:
        self._inner = inner

    @classmethod
    def load(
        cls,
        path: PathLike,
        set: Optional[Mapping[str, Any]] = None,
        allow_outside_paths: bool = False,
    ) -> "Study":
        """Loads ``path``; ``set`` changes values before validation, as the CLI's
        ``--set KEY=VALUE`` (``{"environment.stiffness_n_per_m": 40000}``)."""
        return cls(_gaincert.Study.load(os.fspath(path), dict(set) if set else None, allow_outside_paths))

    @property
    def name(self) -> str:
        """The study's name."""
        return self._inner.name

    @property
    def path(self) -> str:
        """The study file."""
        return os.fspath(self._inner.path)

    @property
    def robot(self) -> Robot:
        """The study's robot."""
        return self._inner.robot

    @property
    def kp(self) -> np.ndarray:
        """The study's Kp (N·m/rad, chain order)."""
        return self._inner.kp

    @property
    def task(self) -> str:
        """The study's task space: ``planar_xy``, ``translation`` or ``full``."""
        return self._inner.task

    @property
    def characteristic_length_m(self) -> Optional[float]:
        """The characteristic length of a ``full`` task space (m), else None."""
        return self._inner.characteristic_length_m

    def certify(
        self,
        h0: Union[None, float, Sequence[float]] = None,
        criterion: Optional[str] = None,
        validate: bool = False,
    ) -> Certificate:
        """``gaincert certify``: ``h0`` replaces the study's values (the first is the proposed
        one); ``criterion`` is ``sampled``, ``eq19`` or ``both`` (default: ``sampled`` for
        studies with ``environment`` and ``simulation``, else ``eq19``); ``validate`` adds the
        closed-loop simulation."""
        values = None if h0 is None else [float(x) for x in np.atleast_1d(h0)]
        text, passed = self._inner.certify_json(values, criterion, validate)
        return Certificate(json.loads(text), passed)

    def simulate(self, h0: float, start: str = "impact") -> Simulation:
        """``gaincert simulate --h0 H0``: one closed-loop run, from the impact (``impact``) or
        in steady sliding (``sliding``)."""
        text, series = self._inner.simulate_raw(float(h0), start)
        return Simulation(json.loads(text), series)

    def check(self, gains: PathLike, **options: Any) -> CommandResult:
        """``gaincert check --study STUDY --gains FILE``; options as the command's flags
        (``h0=``, ``margin=``, ``criterion=``, ``validate=True``, ``baseline=``, ...)."""
        return check(self, gains, **options)

    def optimize(self, certify_h0: float, kp_min: Any, kp_max: Any, **options: Any) -> CommandResult:
        """``gaincert optimize STUDY --certify-h0 H --kp-min ... --kp-max ...``; options as the
        command's flags (``objective=``, ``structure=``, ``out=``, ``no_validate=True``, ...)."""
        return optimize(self, certify_h0, kp_min, kp_max, **options)

    def audit(self, **options: Any) -> CommandResult:
        """``gaincert audit --study STUDY``; options as the command's flags (``generate=``,
        ``seed=``, ``trajectories=``, ``criterion=``, ``out=``, ...)."""
        return audit(self, **options)

    def __repr__(self) -> str:
        return f"<Study {self.name!r} ({self.path})>"


def _value_words(value: Any) -> List[str]:
    """A flag's values as command-line words: mappings as JOINT=VALUE, sequences one per
    value."""
    if isinstance(value, Mapping):
        return [f"{k}={v}" for k, v in value.items()]
    if isinstance(value, (str, bytes, os.PathLike)):
        return [os.fsdecode(value)]
    if isinstance(value, Iterable):
        return [str(v) for v in value]
    return [str(value)]


def _flag_words(options: Mapping[str, Any]) -> List[str]:
    """Keyword options as the command's flags: ``kp_min=`` is ``--kp-min``; True adds a bare
    flag, False and None add nothing; each value of a list or mapping repeats the flag."""
    words: List[str] = []
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            words.append(flag)
            continue
        for v in _value_words(value):
            words += [flag, v]
    return words


def _study_words(study: Union[Study, PathLike]) -> tuple:
    """The study's path and the words that load it as it was loaded."""
    if isinstance(study, Study):
        return study.path, list(study._inner.load_words)
    return os.fspath(study), []


def _run(words: List[str]) -> CommandResult:
    text, passed = _gaincert.run_command(words)
    return CommandResult(json.loads(text), passed)


def check(study: Union[Study, PathLike], gains: PathLike, **options: Any) -> CommandResult:
    """``gaincert check``: the CI gate on a proposed gain file (gaincert JSON or
    ros2_control YAML). The document is the command's ``--format json`` report."""
    path, load = _study_words(study)
    options = {k: v for k, v in options.items() if k != "format"}
    return _run(["check", "--study", path, *load, "--gains", os.fspath(gains), "--format", "json", *_flag_words(options)])


def optimize(
    study: Union[Study, PathLike], certify_h0: float, kp_min: Any, kp_max: Any, **options: Any
) -> CommandResult:
    """``gaincert optimize``: the gains that certify ``certify_h0`` (m/N) within the bounds
    (one value for every joint, a list, or a mapping joint → value). The document is the
    command's ``--json`` report."""
    path, load = _study_words(study)
    words = ["optimize", path, *load, "--certify-h0", str(float(certify_h0))]
    words += _flag_words({"kp_min": kp_min, "kp_max": kp_max, **options})
    return _run(words)


def audit(study: Union[Study, PathLike], **options: Any) -> CommandResult:
    """``gaincert audit``: certifies many trajectories (``generate=N, seed=S``,
    ``trajectories=DIR`` or ``manifest=FILE``); the rows file and histogram are written as the
    command writes them. The document holds ``summary``, ``rows``, ``out`` and
    ``histogram``."""
    path, load = _study_words(study)
    return _run(["audit", "--study", path, *load, *_flag_words(options)])
