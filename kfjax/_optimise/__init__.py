"""Minimising F: the paper's finite-difference AdaGrad and the solvers beyond it (PIPELINE.md 2.5).

One solver a file behind one interface (:mod:`._base`), one entry point, :func:`minimise_loss`.
"""

from ._base import TERMINATION as TERMINATION
from ._base import AbstractSolver as AbstractSolver
from ._base import OptimiseResult as OptimiseResult
from ._base import run_solver as run_solver
from ._minimise import METHODS as METHODS
from ._minimise import calibrated_x as calibrated_x
from ._minimise import jacobian_diagnostics as jacobian_diagnostics
from ._minimise import make_solver as make_solver
from ._minimise import minimise_loss as minimise_loss
from ._problem import Problem as Problem
from ._problem import problem_for as problem_for
from .adagrad import AdaGrad as AdaGrad
from .adagrad_fd import AdaGradFD as AdaGradFD
from .bfgs import BFGS as BFGS
from .gauss_newton import GaussNewton as GaussNewton
from .gd import GradientDescent as GradientDescent
from .levenberg_marquardt import LevenbergMarquardt as LevenbergMarquardt
from .line_search import SteepestDescentLineSearch as SteepestDescentLineSearch
from .map import map_problem as map_problem
