"""Type stubs of the extension module gaincert._gaincert (Rust, PyO3)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class InputError(ValueError):
    """Bad input: a file, field or argument gaincert refuses."""

    file: str
    """The file at fault, or the argument (``kp``, ``q``, ``--margin``)."""
    field: Optional[str]
    """Dotted path of the field, when known."""
    line: Optional[int]
    """1-based line, when the format reports it."""
    column: Optional[int]
    """1-based column, when the format reports it."""
    message: str
    """What is wrong and what is expected."""
    context: Optional[str]
    """What was being done, when the library says (e.g. the optimisation request), or None."""

class GaincertError(RuntimeError):
    """A failure that is not bad input."""

class Robot:
    """A serial chain: a robot JSON or a URDF chain from base to tip."""

    @staticmethod
    def from_urdf(
        path: Union[str, PathLike[str]], base: str, tip: str, tip_offset: Optional[Sequence[float]] = None
    ) -> Robot: ...
    @staticmethod
    def from_json(path: Union[str, PathLike[str]]) -> Robot: ...
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def joint_limits(self) -> npt.NDArray[np.float64]:
        """Shape (n, 2): lower, upper (rad or m)."""
    def fk(self, q: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """World tip position (m): (3,) for q of shape (n,), (N, 3) for (N, n)."""
    def jacobian(
        self, q: npt.ArrayLike, task: str = "translation", characteristic_length_m: Optional[float] = None
    ) -> npt.NDArray[np.float64]:
        """Task Jacobian: (m, n) for q of shape (n,), (N, m, n) for (N, n)."""

class Study:
    @staticmethod
    def load(
        path: Union[str, PathLike[str]], set: Optional[Mapping[str, Any]] = None, allow_outside_paths: bool = False
    ) -> Study: ...
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def kp(self) -> npt.NDArray[np.float64]: ...
    @property
    def task(self) -> str: ...
    @property
    def characteristic_length_m(self) -> Optional[float]: ...
    @property
    def load_words(self) -> List[str]: ...
    def certify_json(
        self, h0: Optional[Sequence[float]] = None, criterion: Optional[str] = None, validate: bool = False
    ) -> Tuple[str, bool]: ...
    def simulate_raw(self, h0: float, start: str = "impact") -> Tuple[str, Dict[str, npt.NDArray[Any]]]: ...

def sensitivity(
    robot: Robot,
    kp: Sequence[float],
    q: npt.ArrayLike,
    task: str = "translation",
    characteristic_length_m: Optional[float] = None,
) -> Dict[str, Union[float, npt.NDArray[np.float64]]]:
    """σmin(S), σmax(S) (m/N), σmin(J) (m/rad) and manipulability at each configuration:
    keys ``sigma_min_s``, ``sigma_max_s``, ``sigma_min_j``, ``manipulability``."""

def run_command(words: List[str]) -> Tuple[str, bool]: ...
