"""Typing stubs of the `microassist` package (the classes are in `microassist.envs` and
`microassist.vector`, whose annotations type checkers read through `py.typed`)."""

from collections.abc import Callable
from os import PathLike
from typing import Any

import numpy.typing as npt

from .envs import CONTROL_HZ as CONTROL_HZ
from .envs import TIME_LIMIT_S as TIME_LIMIT_S
from .envs import AssistEnv as AssistEnv
from .envs import OperateEnv as OperateEnv
from .envs import default_models as default_models
from .envs import max_episode_steps as max_episode_steps
from .envs import models_argument as models_argument
from .vector import AssistVectorEnv as AssistVectorEnv
from .vector import OperateVectorEnv as OperateVectorEnv

__version__: str

def bench(
    scenario: str | PathLike[str],
    out: str | PathLike[str],
    policy: Callable[[dict[str, Any]], npt.ArrayLike] | None = None,
    *,
    make_policy: Callable[[], Callable[[dict[str, Any]], npt.ArrayLike]] | None = None,
    models: str | PathLike[str] | None = None,
) -> dict[str, Any]: ...
def write_synthetic_models(dir: str | PathLike[str], seed: int) -> None: ...
def operator_names() -> list[str]: ...
