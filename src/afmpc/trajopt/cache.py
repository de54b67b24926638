"""Built NLPs kept for reuse: building one takes seconds, solving it a fraction of that.

The cache lives in memory. Kept on disk it would not make a cold ``afmpc plan`` faster, measured
on a 5-stone layout (machine under load): ``casadi.nlpsol`` takes 9.0 of the 9.5 s build
(the SX Jacobian and Lagrangian Hessian); the built solver serialises to 121 MB, which
``casadi.Function.load`` reads back in 7.9 s; generated C code is 40 MB (20 s to write) and
``gcc -O1`` had not compiled it after 10 minutes.
"""

from __future__ import annotations

from afmpc.model import RobotModel
from afmpc.trajopt.nlp import TrajOptProblem
from afmpc.trajopt.options import GaitLayout, TrajOptOptions


class ProblemCache:
    """The robot model and the problems built on it, keyed by (layout, options).

    A problem depends on the course only through bounds and parameters, so every course with the
    same gait layout reuses one. ``model`` None: the packaged robot, loaded on first use.
    """

    def __init__(self, model: RobotModel | None = None) -> None:
        self._model = model
        self._problems: dict[tuple[GaitLayout, TrajOptOptions], TrajOptProblem] = {}

    @property
    def model(self) -> RobotModel:
        if self._model is None:
            self._model = RobotModel()
        return self._model

    def problem(self, layout: GaitLayout, options: TrajOptOptions) -> TrajOptProblem:
        """The NLP for ``layout`` and ``options``, built on first use."""
        key = (layout, options)
        if key not in self._problems:
            self._problems[key] = TrajOptProblem(layout, options, self.model)
        return self._problems[key]

    def __len__(self) -> int:
        return len(self._problems)

    def clear(self) -> None:
        """Forget the built problems (the model stays)."""
        self._problems.clear()


#: The cache :func:`afmpc.trajopt.plan_trajectory` uses when given none.
DEFAULT_CACHE = ProblemCache()
